"""The files between stages are read and written only through synthloc.contracts (issue 22 part 2)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from conftest import ROOT

from synthloc.contracts import frames, joint_models, overlap, revisit_gap, shards
from synthloc.utils import SynthlocError

CODE = [p for d in ("src", "bench", "workflow") for p in (ROOT / d).rglob("*") if p.suffix in (".py", ".smk")]


def test_the_revisit_gap_file_is_named_only_by_its_contract():
    """A module that spells the file's name parses it by hand (or will): only the contract may."""
    found = [
        f"{p.relative_to(ROOT)}:{n}"
        for p in CODE
        if "contracts" not in p.parts
        for n, line in enumerate(p.read_text().splitlines(), 1)
        if re.search(r"revisit_gap\.json|\"revisit_gap\"\s*/|/ \"revisit_gap", line)
    ]
    assert CODE and not found, f"the revisit gap file named outside synthloc/contracts: {found}"


def test_revisit_gap_round_trip_and_bad_files(tmp_path):
    g = revisit_gap.RevisitGap(
        2.5, "planted", 0.3, [{"sequence": "a/t00", "gap_s": 2.0}, {"sequence": "b", "gap_s": float("nan")}]
    )
    p = tmp_path / "gap.json"
    revisit_gap.write(p, g)
    back = revisit_gap.read(p)
    assert back.gap_s == 2.5 and back.source == "planted" and back.chosen_on() == ["a/t00"]
    assert json.loads(p.read_text())["sequences"][1]["gap_s"] is None  # NaN is not JSON
    for bad, why in (("{", "cannot read"), ('{"gap": 1}', "cannot read"), ('{"gap_s": -1}', ">= 0")):
        p.write_text(bad)
        with pytest.raises(SynthlocError, match=why) as e:
            revisit_gap.gap_s(p)
        assert str(p) in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(SynthlocError, match="cannot read"):
        revisit_gap.read(tmp_path / "missing.json")


def test_the_overlap_matrix_is_loaded_and_saved_only_by_its_contract():
    """np.load / np.save of a variable named like the overlap matrix, or the file's name in code, outside the
    contract: a second reader with its own checks (issue 22: shards and pairs had two)."""
    pattern = re.compile(r"np\.(load|save)\((overlap|out_npy|op\b|o\b|path\b.*overlap)|[\"']overlap\.npy[\"']")
    found = [
        f"{p.relative_to(ROOT)}:{n}"
        for p in CODE
        if "contracts" not in p.parts
        for n, line in enumerate(p.read_text().splitlines(), 1)
        if pattern.search(line)
    ]
    assert not found, f"the overlap matrix read or written outside synthloc/contracts: {found}"


def test_overlap_round_trip_mirror_and_bad_files(tmp_path):
    O = np.array([[1.0, 0.5, 0.2], [0.4, 1.0, 0.3], [0.1, 0.9, 1.0]], np.float32)
    p = tmp_path / "overlap.npy"
    overlap.write(p, O)
    back = overlap.read(p)
    assert back.dtype == np.float32 and np.array_equal(back, O)
    assert isinstance(overlap.read(p, mmap=True), np.memmap)
    S = overlap.read_pairs(p)
    assert S.dtype == np.float64 and np.allclose(S, [[1, 0.5, 0.2], [0.5, 1, 0.3], [0.2, 0.3, 1]])
    assert overlap.relpath("tum/fr1") == "overlap/tum/fr1/overlap.npy"
    for bad, why in (
        (np.zeros((3, 4), np.float32), "square"),
        (np.ones((2, 2), np.int64), "floating point"),
        (np.full((2, 2), 1.5, np.float32), r"\[0, 1\]"),
        (np.array([[np.nan, 0], [0, 1]], np.float32), "finite"),
    ):
        np.save(p, bad)
        with pytest.raises(SynthlocError, match=why) as e:
            overlap.read(p)
        assert str(p) in str(e.value) and "\n" not in str(e.value)
        with pytest.raises(SynthlocError, match=why):
            overlap.write(tmp_path / "never.npy", bad)
        assert not (tmp_path / "never.npy").exists()
    p.write_bytes(b"not a npy")
    with pytest.raises(SynthlocError, match="cannot read the overlap matrix"):
        overlap.read(p)


def test_descriptor_files_round_trip_and_bad_files(tmp_path):
    import pandas as pd

    from synthloc.contracts import descriptors as d

    X = np.arange(12, dtype=np.float64).reshape(4, 3)
    p = tmp_path / d.matrix_name(d.FILES["Depth"])
    d.write_matrix(p, X)
    assert np.load(p).dtype == np.float32 and np.array_equal(d.read_matrix(p, 4), X)
    with pytest.raises(SynthlocError, match="4 descriptor rows but the overlap matrix has 5"):
        d.read_matrix(p, 5)
    np.save(p, np.array([[1.0, np.inf]]))
    with pytest.raises(SynthlocError, match="NaN or infinite"):
        d.read_matrix(p)
    np.save(p, np.zeros(3))
    with pytest.raises(SynthlocError, match="N x F"):
        d.read_matrix(p)
    f = tmp_path / d.FRAMES
    table = pd.DataFrame({"index": [0, 1, 2], "timestamp": [0.0, 0.5, 1.0], "rgb": ["a"] * 3, "depth": ["b"] * 3})
    d.write_frames(f, table)
    assert np.array_equal(d.read_timestamps(f, 3), [0.0, 0.5, 1.0])
    with pytest.raises(SynthlocError, match="3 frames, but the overlap matrix has 4"):
        d.read_timestamps(f, 4)
    d.write_frames(f, table.assign(timestamp=[0.0, 1.0, 0.5]))
    with pytest.raises(SynthlocError, match="increase strictly") as e:
        d.read_timestamps(f)
    assert str(f) in str(e.value)
    with pytest.raises(SynthlocError, match="lacks the columns"):
        d.write_frames(tmp_path / "x.csv", table.drop(columns=["timestamp"]))
    m = tmp_path / d.META
    d.write_meta(m, {"b": 1, "a": [2]})
    assert list(d.read_meta(m)) == ["b", "a"] and d.read_meta(None) == {}
    m.write_text("- a list\n")
    with pytest.raises(SynthlocError, match="must be a mapping"):
        d.read_meta(m)


def test_the_evaluation_and_the_joint_model_import_no_torch():
    """They read the descriptor files through the contract, not through the stage that made them (which needs
    torch): importing them stays cheap and a CPU-only analysis machine needs no torch."""
    import subprocess
    import sys

    code = (
        "import sys, synthloc.evaluate, synthloc.joint, synthloc.contracts.descriptors, synthloc.contracts.shards; "
        "print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_the_joint_models_file_is_named_only_by_its_contract():
    pattern = re.compile(r"(?<!\")\"models\.json\"|/models\.json[\"']|'models\.json'")
    found = [
        f"{p.relative_to(ROOT)}:{n}"
        for p in CODE
        if "contracts" not in p.parts
        for n, line in enumerate(p.read_text().splitlines(), 1)
        if pattern.search(line)
    ]
    assert not found, f"the joint models file named outside synthloc/contracts: {found}"


def planted_models() -> dict:
    return {
        "response": "O",
        "intensity": {"file": "intensity_imagenet.npy", "method": "Intensity-ImageNet"},
        "models": {
            "D + I": {
                "terms": ["Intercept", "D", "I"],
                "intensity": "Intensity-ImageNet",
                "OLS": {"Intercept": 0.9, "D": -0.4, "I": -0.1},
                "MM": {"Intercept": 0.8, "D": -0.5, "I": -0.05},
            }
        },
    }


def test_joint_models_round_trip_and_bad_files(tmp_path):
    p = tmp_path / "models.json"
    joint_models.write(p, planted_models())
    assert joint_models.read(p)["models"]["D + I"]["MM"]["D"] == -0.5
    bad_docs = []
    d = planted_models()
    del d["models"]["D + I"]["intensity"]  # a file from before joint.intensity: refused, not guessed
    bad_docs.append((d, "intensity method None"))
    d = planted_models()
    del d["models"]["D + I"]["MM"]["I"]
    bad_docs.append((d, r"\(MM\) lacks coefficients"))
    bad_docs.append(({"response": "O"}, "no 'models' mapping"))
    for doc, why in bad_docs:
        with pytest.raises(SynthlocError, match=why):
            joint_models.write(tmp_path / "never.json", doc)
        assert not (tmp_path / "never.json").exists()
        p.write_text(json.dumps(doc))
        with pytest.raises(SynthlocError, match=why) as e:
            joint_models.read(p)
        assert str(p) in str(e.value)
    p.write_text("{")
    with pytest.raises(SynthlocError, match="not a joint models file"):
        joint_models.read(p)


def test_frames_and_pair_shards_are_checked_where_they_are_read(tmp_path):
    import pandas as pd

    f = tmp_path / "hha.npy"
    np.save(f, np.zeros((4, 8, 8, 3), np.uint8))
    (tmp_path / "hha.json").write_text(json.dumps({"modality": "hha"}))
    assert frames.open_frames(f, 8, "hha").shape == (4, 8, 8, 3)
    with pytest.raises(SynthlocError, match="holds 'hha' frames"):
        frames.open_frames(f, 8, "rgb")
    with pytest.raises(SynthlocError, match="expects 16 px"):
        frames.open_frames(f, 16)
    np.save(f, np.zeros((4, 8, 8), np.uint8))
    with pytest.raises(SynthlocError, match="uint8 N x S x S x 3"):
        frames.open_frames(f)
    rows = pd.DataFrame(
        {"trajectory": ["a/t00"] * 2, "i": np.int32([0, 1]), "j": np.int32([2, 3]), "O": np.float32([0.9, 0.1])}
    ).assign(label=np.int8([1, 0]), hard=np.int8([0, 1]))
    shards.write_split([rows], tmp_path / "train", 1, "train")
    back = shards.read_split(tmp_path / "train")
    assert len(back) == 2 and list(back.columns) == [*shards.PAIR_COLUMNS, "hard"]
    rows.drop(columns=["hard"]).to_parquet(tmp_path / "train" / "part-00000.parquet", index=False)
    with pytest.raises(SynthlocError, match="lacks columns") as e:  # no silent hard = 0 for an old shard
        shards.read_split(tmp_path / "train")
    assert "part-00000.parquet" in str(e.value)
    with pytest.raises(SynthlocError, match="no pair shards"):
        shards.read_split(tmp_path / "nothing")


def test_the_report_restates_no_config_default():
    """The report gets the validated config (defaults filled by the schema): a `.get("key", default)` on the config
    or on a block taken from it (`pn = config["posenet"]`) is a second source of that default, which drifts (issue
    22 part 5)."""
    found = []
    for p in sorted((ROOT / "src" / "synthloc" / "report").glob("*.py")):
        text = p.read_text()
        blocks = set(re.findall(r"\b(\w+) = config\[", text))
        names = "|".join(["config", *sorted(blocks)])
        pattern = re.compile(rf"\b({names})(\[[\"']\w+[\"']\])*\.get\(\s*[\"']\w+[\"']\s*,")
        found += [f"{p.relative_to(ROOT)}:{n}" for n, line in enumerate(text.splitlines(), 1) if pattern.search(line)]
    assert not found, f"config defaults restated in the report: {found}"


def test_the_default_grep_catches_a_planted_get():
    pattern = re.compile(r"\b(config|pn)(\[[\"']\w+[\"']\])*\.get\(\s*[\"']\w+[\"']\s*,")
    assert pattern.search('x = pn.get("ci", 0.95)') and pattern.search('config["eval"].get("x", 1)')
    assert not pattern.search('t.get("method", [])') and not pattern.search("pn['ci']")
    assert not pattern.search('config["roles"].get("siamese_train")')  # an optional key without a default
