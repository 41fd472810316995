"""The rule files share no globals: each reads only PLAN and common.smk, so any include order gives the same DAG."""

import random
import re
import subprocess
from pathlib import Path

import pytest
from conftest import ROOT, SHARED_DATA, SNAKEMAKE

RULES = ROOT / "workflow" / "rules"
STAGES = [p for p in sorted(RULES.glob("*.smk")) if p.name != "common.smk"]


def defined_globals(text: str) -> set[str]:
    """Upper-case names a rule file assigns at top level (`NAME = ...`, also `NAME: type = ...`)."""
    return set(re.findall(r"^([A-Z][A-Z0-9_]+)\s*(?::[^=\n]*)?=", text, flags=re.M))


def used_globals(text: str) -> set[str]:
    """Upper-case identifiers a rule file mentions (outside comments and strings is close enough for names)."""
    code = "\n".join(line.split("#", 1)[0] for line in text.splitlines())
    code = re.sub(r"\"[^\"\n]*\"|'[^'\n]*'", "", code)
    return set(re.findall(r"\b([A-Z][A-Z0-9_]{2,})\b", code))


def foreign_globals(files: dict[str, str], common: str) -> dict[str, set[str]]:
    """Per rule file, the names it uses that another rule file (not common.smk, not itself) defines."""
    own = {name: defined_globals(text) for name, text in files.items()}
    shared = defined_globals(common)
    out = {}
    for name, text in files.items():
        others = set().union(*(d for n, d in own.items() if n != name)) - own[name] - shared
        bad = used_globals(text) & others
        if bad:
            out[name] = bad
    return out


def test_the_globals_check_finds_a_planted_cross_file_global():
    files = {"a.smk": "TRAIN = PLAN.siamese_train()\n", "b.smk": "rule x:\n    input: [f for f in TRAIN]\n"}
    assert foreign_globals(files, "PLAN = Plan(config)\n") == {"b.smk": {"TRAIN"}}
    assert foreign_globals({"a.smk": "X_Y = 1\n", "b.smk": "Z = PLAN.x  # X_Y\n"}, "PLAN = 1\n") == {}


def test_no_rule_file_reads_another_rule_files_globals():
    files = {p.name: p.read_text() for p in STAGES}
    assert foreign_globals(files, (RULES / "common.smk").read_text()) == {}


def dag(snakefile: Path, workdir: Path, configfile: Path) -> list[str]:
    """The jobs of a forced dry run as sorted 'rule | outputs | inputs' lines."""
    cmd = [
        SNAKEMAKE,
        "-s",
        str(snakefile),
        "-n",
        "--forceall",
        "--workflow-profile",
        "none",
        "--cores",
        "2",
        "all",
        "--directory",
        str(workdir),
        "--configfile",
        str(configfile),
        "--config",
        f"data_root={SHARED_DATA}",
    ]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    jobs, cur = [], None
    for line in p.stdout.splitlines():
        m = re.match(r"^(?:local)?rule (\w+):", line)
        if m:
            cur = {"rule": m.group(1), "input": "", "output": ""}
            jobs.append(cur)
        elif cur is not None and (m := re.match(r"^    (input|output): (.*)", line)):
            cur[m.group(1)] = ", ".join(sorted(m.group(2).split(", ")))
        elif not line.startswith("    "):
            cur = None
    return sorted(f"{j['rule']} | {j['output']} | {j['input']}" for j in jobs)


@pytest.mark.parametrize("config_name", ["config.yaml", "smoke.yaml"])
def test_any_include_order_gives_the_same_dag(tmp_path, config_name):
    text = (ROOT / "Snakefile").read_text()
    includes = re.findall(r"^include: \"workflow/rules/(\w+)\.smk\"$", text, flags=re.M)
    assert includes[0] == "common" and sorted(includes[1:]) == sorted(p.stem for p in STAGES)
    stages = includes[1:]
    random.Random(1).shuffle(stages)
    stages = stages[::-1] if stages == includes[1:] else stages
    shuffled = re.sub(
        r"(^include: .*\n)+",
        "".join(f'include: "{RULES}/{s}.smk"\n' for s in ["common", *stages]),
        text,
        count=1,
        flags=re.M,
    )
    shuffled = shuffled.replace('validate(config, "config/schema', f'validate(config, "{ROOT}/config/schema')
    shuffled = shuffled.replace(
        'os.path.join(workflow.basedir, "config", "config.yaml")', f'"{ROOT}/config/config.yaml"'
    )
    assert shuffled.count("include:") == len(includes) and str(ROOT) in shuffled
    (tmp_path / "Snakefile").write_text(shuffled)
    config = ROOT / "config" / config_name
    original = dag(ROOT / "Snakefile", tmp_path / "a", config)
    reordered = dag(tmp_path / "Snakefile", tmp_path / "b", config)
    assert len(original) > 50
    assert reordered == original


def test_every_path_between_stages_is_spelled_in_common_smk():
    """A rule file names its files through common.smk's helpers (scene_file, shard_file, eval_file, ...), never by
    spelling a results/ path itself: the path of a file two stages share is then written in one place (issue 22)."""
    found = [
        f"{p.name}:{n}: {line.strip()}"
        for p in STAGES
        for n, line in enumerate(p.read_text().splitlines(), 1)
        if re.search(r"\bres\(f?[\"']", line)
    ]
    assert not found, "results/ paths spelled in rule files: " + "; ".join(found)
    assert re.search(r"\bres\(f?[\"']", 'x = res("eval/fscores.csv")') and not re.search(
        r"\bres\(f?[\"']", "x = res(BOW_VOCABULARY)"
    )
