"""One stage, one entry (issue 22 part 1): every rule runs `main(conf, inputs, outputs, threads)` of the module that
`synthloc.stage.STAGES` names, through the same two-line script; what an entry reads is what its rule provides.

The rule files are read as text (snakefmt keeps them regular: a section header at 4 spaces, its named items at
8), so a renamed input, a param the entry expects but the rule no longer passes, or a rule without an entry fails
here, not half-way through a run.
"""

from __future__ import annotations

import re

import pytest
from conftest import ROOT

from synthloc import stage
from synthloc.imports import closure
from synthloc.utils import SynthlocError

RULES = ROOT / "workflow" / "rules"
SCRIPT = "from synthloc.smk import stage\n\nstage(snakemake)  # the rule's entry: synthloc.stage.STAGES\n"


def rule_blocks(text: str) -> dict[str, str]:
    """rule name -> its block of lines."""
    out, name, lines = {}, None, []
    for line in text.splitlines():
        m = re.match(r"rule (\w+):", line)
        if m or (name and line and not line.startswith((" ", "#"))):
            if name:
                out[name] = "\n".join(lines)
            name, lines = (m.group(1), []) if m else (None, [])
            continue
        if name:
            lines.append(line)
    if name:
        out[name] = "\n".join(lines)
    return out


def sections(block: str) -> dict[str, str]:
    """section name (input, output, params, script, ...) -> its text."""
    out, cur = {}, None
    for line in block.splitlines():
        m = re.match(r" {4}(\w+):(.*)", line)
        if m:
            cur = m.group(1)
            out[cur] = m.group(2) + "\n"
        elif cur:
            out[cur] += line + "\n"
    return out


def named(section: str) -> set[str]:
    return set(re.findall(r"^ {8}(\w+)=", section, flags=re.M))


def rules() -> dict[str, dict]:
    """rule -> its names as Snakemake loads the workflow (default config): wildcards, named inputs (None when an
    input function decides them at DAG time), outputs and params; and from the text, its script and code lists."""
    from snakemake.api import SnakemakeApi
    from snakemake.settings.types import (
        ConfigSettings,
        DeploymentSettings,
        OutputSettings,
        ResourceSettings,
        StorageSettings,
        WorkflowSettings,
    )

    text = {}
    for f in sorted(RULES.glob("*.smk")):
        for name, block in rule_blocks(f.read_text()).items():
            s = sections(block)
            text[name] = {
                "file": f.name,
                "script": re.search(r'"\.\./scripts/(\w+)\.py"', s.get("script", "")),
                "code": re.findall(r"code\(([^)]*)\)", s.get("params", "")),
                "dynamic_inputs": "unpack(" in s.get("input", ""),
            }
    work = ROOT / ".pytest_cache" / "stage_rules"
    work.mkdir(parents=True, exist_ok=True)
    with SnakemakeApi(OutputSettings(quiet={"all"})) as api:
        wf = api.workflow(
            resource_settings=ResourceSettings(cores=2),
            config_settings=ConfigSettings(),
            storage_settings=StorageSettings(),
            workflow_settings=WorkflowSettings(),
            deployment_settings=DeploymentSettings(),
            snakefile=ROOT / "Snakefile",
            workdir=work,
        )._workflow
        out = {}
        for r in wf.rules:
            if r.name not in text:
                continue
            out[r.name] = {
                **text[r.name],
                "wildcards": set(r.wildcard_names),
                "inputs": set(r.input._names or {}),
                "outputs": set(r.output._names or {}),
                "params": set(r.params._names or {}),
            }
    return out


RULE_TABLE = rules()
WORKFLOW_RULES = sorted(r for r, d in RULE_TABLE.items() if d["script"])


def test_the_rule_parser_reads_a_planted_rule():
    text = (
        "rule a:\n    input:\n        seq=res('x/{d}'),\n        unpack(f),\n    output:\n"
        '        out=res(\'y/{d}/{s,[a-z]+}.npy\'),\n    params:\n        k=1,\n        code=code("m", "n"),\n'
        '    script:\n        "../scripts/a.py"\n\n\nTARGETS = []\n'
    )
    (name, block), *_ = rule_blocks(text).items()
    s = sections(block)
    assert name == "a" and named(s["input"]) == {"seq"} and named(s["output"]) == {"out"}
    assert named(s["params"]) == {"k", "code"} and 'code("m", "n")' in s["params"]


def test_every_rule_with_a_script_has_an_entry_and_the_same_two_lines():
    assert len(WORKFLOW_RULES) >= 29
    assert sorted(stage.STAGES) == WORKFLOW_RULES, "STAGES and the rule files name different rules"
    for r in WORKFLOW_RULES:
        assert RULE_TABLE[r]["script"].group(1) == r, f"rule {r} runs another rule's script"
        assert (ROOT / "workflow" / "scripts" / f"{r}.py").read_text() == SCRIPT, f"workflow/scripts/{r}.py"
        assert callable(stage.entry(r))


@pytest.mark.parametrize("rule", WORKFLOW_RULES)
def test_an_entry_reads_only_what_its_rule_provides(rule):
    d, names = RULE_TABLE[rule], stage.entry_names(rule)
    assert not d["params"] & d["wildcards"], f"rule {rule}: params shadow wildcards"
    assert names["conf"] <= (d["params"] | d["wildcards"]) - {"code"}, (
        f"rule {rule} ({d['file']}) does not pass conf {sorted(names['conf'] - d['params'] - d['wildcards'])}"
    )
    assert names["outputs"] <= d["outputs"], f"rule {rule}: no outputs {sorted(names['outputs'] - d['outputs'])}"
    if not d["dynamic_inputs"] and d["inputs"]:
        assert names["inputs"] <= d["inputs"], f"rule {rule}: no inputs {sorted(names['inputs'] - d['inputs'])}"


@pytest.mark.parametrize("rule", WORKFLOW_RULES)
def test_a_rules_code_hash_covers_its_entry(rule):
    mods = [m for args in RULE_TABLE[rule]["code"] for m in re.findall(r'"([\w.]+)"', args)]
    assert f"{stage.STAGES[rule]}" in closure(mods), f"rule {rule}: code(...) does not cover {stage.STAGES[rule]}"


def test_entry_names_finds_every_way_an_entry_reads_a_name(monkeypatch, tmp_path):
    import sys
    import types

    mod = types.ModuleType("toy_stage")
    src = (
        "def main(conf, inputs, outputs, threads=1):\n"
        "    a = inputs.seq\n    b = inputs['frames']\n    c = inputs.get('net')\n"
        "    d = 'mesh' in inputs.keys()\n    e = outputs.table\n    f = conf['seed'] + conf.get('k', 0)\n"
    )
    path = tmp_path / "toy_stage.py"
    path.write_text(src)
    exec(compile(src, str(path), "exec"), mod.__dict__)
    monkeypatch.setitem(sys.modules, "toy_stage", mod)
    monkeypatch.setitem(stage.STAGES, "toy", "toy_stage")
    assert stage.entry_names("toy") == {
        "inputs": {"seq", "frames", "net", "mesh"},
        "outputs": {"table"},
        "conf": {"seed", "k"},
    }
    # a package helper the entry hands `conf` to is read too, under its own parameter name
    helper = (
        "def main(conf, inputs, outputs, threads=1):\n    return settings(conf, inputs.gap)\n"
        "def settings(c, gap):\n    return c['n_bootstrap'], c.get('seed')\n"
    )
    (tmp_path / "toy_stage.py").write_text(helper)
    mod.__dict__.clear()
    mod.__dict__["__name__"] = "synthloc_toy"
    exec(compile(helper, str(tmp_path / "toy_stage.py"), "exec"), mod.__dict__)
    mod.settings.__module__ = "synthloc.toy"
    assert stage.entry_names("toy") == {"inputs": {"gap"}, "outputs": set(), "conf": {"n_bootstrap", "seed"}}
    with pytest.raises(SynthlocError, match="no rule 'nope'"):
        stage.entry("nope")


def test_conf_refuses_a_param_shadowing_a_wildcard_and_drops_the_code_hash():
    assert stage.conf_of({"scene": "a"}, {"seed": 1, "code": "x"}) == {"scene": "a", "seed": 1}
    with pytest.raises(SynthlocError, match="shadow wildcards"):
        stage.conf_of({"scene": "a"}, {"scene": {"type": "box"}})
    files = stage.Files({"seq": "a/b"})
    assert files.seq == "a/b" and files.get("x") is None
    with pytest.raises(SynthlocError, match="no file named 'x'"):
        _ = files.x
