"""The ablation-study driver: overlays from dotted keys, folder seeding, and paired variant-minus-reference
differences that find a planted improvement and report none for an identical variant."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import loop_sequence

from synthloc import study
from synthloc.utils import SynthlocError

EVAL = {"positive_overlap": 0.3, "n_bootstrap": 200, "block_s": 1.0, "min_blocks": 8}


def fake_run(folder, key, depth, intensity, O, auc0=0.9, auc1=0.95):
    """The files `study.compare` reads from one finished run."""
    n = len(O)
    d = folder / "results" / "descriptors" / key
    d.mkdir(parents=True)
    np.save(d / "depth.npy", depth)
    np.save(d / "intensity.npy", intensity)
    pd.DataFrame({"frame": range(n), "timestamp": np.arange(n) / 3.0}).to_csv(d / "frames.csv", index=False)
    o = folder / "results" / "overlap" / key
    o.mkdir(parents=True)
    np.save(o / "overlap.npy", O)
    e = folder / "results" / "eval"
    e.mkdir(parents=True)
    (e / "revisit_gap.json").write_text(json.dumps({"gap_s": 2.0}))
    pd.DataFrame([{"key": key, "role": "evaluation", "kind": "procedural synthetic"}]).to_csv(
        e / "fscores.csv", index=False
    )
    m = folder / "results" / "models" / "siamese" / "depth"
    m.mkdir(parents=True)
    pd.DataFrame({"iteration": [0, 100], "val_auc": [auc0, auc1]}).to_csv(m / "train_log.csv", index=False)
    (folder / "study_run.json").write_text(json.dumps({"wall_s": 1.0, "commit": "abc", "date": "today"}))
    for rule, seconds in (("render", 2.5), ("train", 4.0)):
        (folder / "benchmarks" / rule).mkdir(parents=True)
        (folder / "benchmarks" / rule / "a.tsv").write_text(f"s\th:m:s\n{seconds}\t0:00:0{int(seconds)}\n")


def write_study(tmp_path, variants):
    f = tmp_path / "study.yaml"
    f.write_text(yaml.safe_dump({"workdir": str(tmp_path / "w"), "reference": "base", "variants": variants}))
    return study.load_study(f)


def test_nested_overlay_and_bad_keys():
    assert study.nested({"a.b": 1, "a.c": [2], "d": 3}) == {"a": {"b": 1, "c": [2]}, "d": 3}
    with pytest.raises(SynthlocError, match="inside 'a'"):
        study.nested({"a": 1, "a.b": 2})


def test_study_file_errors_name_the_problem(tmp_path):
    with pytest.raises(SynthlocError, match="reference 'base' is not one of"):
        write_study(tmp_path, {"other": {"set": {}}})
    with pytest.raises(SynthlocError, match="variants.x.set must map"):
        write_study(tmp_path, {"base": {}, "x": {"set": [1]}})


def test_seed_folder_copies_outputs_and_metadata(tmp_path):
    src, dst = tmp_path / "a", tmp_path / "b"
    (src / "results" / "x").mkdir(parents=True)
    (src / "results" / "x" / "f.txt").write_text("1")
    (src / ".snakemake" / "metadata").mkdir(parents=True)
    (src / ".snakemake" / "metadata" / "m").write_text("meta")
    (src / ".snakemake" / "locks").mkdir(parents=True)
    study.seed_folder(src, dst)
    assert (dst / "results" / "x" / "f.txt").read_text() == "1"
    assert (dst / ".snakemake" / "metadata" / "m").read_text() == "meta"
    assert not (dst / ".snakemake" / "locks").exists()


def test_compare_finds_a_planted_improvement_and_none_for_an_identical_variant(tmp_path):
    n, key = 150, "synthetic/room/t00"
    s = loop_sequence(n, 0, loops=3.0, noise=(2.0, 0.5, 0.6))
    oracle = loop_sequence(n, 0, loops=3.0, noise=(0.01, 0.5, 0.6))
    st = write_study(tmp_path, {"base": {}, "same": {"set": {"seed": 1}}, "better": {"set": {"seed": 2}}})
    fake_run(st.folder("base"), key, s["depth"], s["intensity"], s["overlap"], 0.93, 0.95)
    fake_run(st.folder("same"), key, s["depth"], s["intensity"], s["overlap"])
    fake_run(st.folder("better"), key, oracle["depth"], s["intensity"], s["overlap"], 0.7, 0.99)
    diffs, runs = study.compare(st, EVAL, seed=3)
    assert set(runs["variant"]) == {"base", "same", "better"}
    assert runs.set_index("variant").loc["better", "val_auc_init"] == pytest.approx(0.7)
    assert (runs["job_s"] == 6.5).all(), "job time sums every benchmark of the run"
    same = diffs[diffs["variant"] == "same"]
    assert (same["diff"] == 0).all() and not same["excludes_zero"].any()
    better = diffs[(diffs["variant"] == "better") & (diffs["method"] == "Depth")].set_index("metric")
    for metric in study.METRICS:
        assert better.loc[metric, "diff"] > 0.2
        assert better.loc[metric, "low"] > 0, "an oracle descriptor must beat a noisy one with an interval"
    md = study.markdown(st, diffs, runs, "cmd")
    assert "| better |" in md and "`cmd`" in md


def test_compare_refuses_runs_over_different_frames(tmp_path):
    key = "synthetic/room/t00"
    a, b = loop_sequence(60, 0), loop_sequence(50, 0)
    st = write_study(tmp_path, {"base": {}, "v": {}})
    fake_run(st.folder("base"), key, a["depth"], a["intensity"], a["overlap"])
    fake_run(st.folder("v"), key, b["depth"], b["intensity"], b["overlap"])
    with pytest.raises(SynthlocError, match="other frames"):
        study.compare(st, EVAL, seed=3)


def test_compare_to_takes_differences_against_the_named_variant(tmp_path):
    """A second seed is compared with the first, not with the reference: planted so that the two answers differ
    (the variant equals `better`, so against `better` every difference is 0, against the base it is large)."""
    n, key = 150, "synthetic/room/t00"
    s = loop_sequence(n, 0, loops=3.0, noise=(2.0, 0.5, 0.6))
    oracle = loop_sequence(n, 0, loops=3.0, noise=(0.01, 0.5, 0.6))
    variants = {"base": {}, "better": {"set": {"seed": 2}}, "again": {"set": {"seed": 3}, "compare_to": "better"}}
    st = write_study(tmp_path, variants)
    assert st.base_of("again") == "better" and st.base_of("better") == "base"
    fake_run(st.folder("base"), key, s["depth"], s["intensity"], s["overlap"])
    for name in ("better", "again"):
        fake_run(st.folder(name), key, oracle["depth"], s["intensity"], s["overlap"])
    diffs, runs = study.compare(st, EVAL, seed=3)
    again = diffs[diffs["variant"] == "again"]
    assert (again["compared_with"] == "better").all() and (again["diff"] == 0).all()
    better = diffs[(diffs["variant"] == "better") & (diffs["method"] == "Depth")]
    assert (better["compared_with"] == "base").all() and (better["diff"] > 0.2).all()
    assert runs.set_index("variant").loc["again", "compared_with"] == "better"
    assert "| again | better |" in study.markdown(st, diffs, runs, "cmd")


def test_compare_to_must_name_another_variant_that_ran(tmp_path):
    with pytest.raises(SynthlocError, match="variants.x.compare_to 'nope' must name another variant"):
        write_study(tmp_path, {"base": {}, "x": {"compare_to": "nope"}})
    with pytest.raises(SynthlocError, match="compare_to 'x' must name another"):
        write_study(tmp_path, {"base": {}, "x": {"compare_to": "x"}})
    key = "synthetic/room/t00"
    a = loop_sequence(60, 0)
    st = write_study(tmp_path, {"base": {}, "v": {}, "w": {"compare_to": "v"}})
    fake_run(st.folder("base"), key, a["depth"], a["intensity"], a["overlap"])
    fake_run(st.folder("w"), key, a["depth"], a["intensity"], a["overlap"])
    with pytest.raises(SynthlocError, match="compared with 'v', which has not run"):
        study.compare(st, EVAL, seed=3)


def test_judged_counts_where_an_effect_exceeds_a_seed_spread(tmp_path):
    """Planted: `effect` is identical to the base (|diff| 0 everywhere) while the second seed `noise` moves
    Depth a lot, so the effect is larger nowhere; swapped roles it is larger wherever the spread moved."""
    n, key = 150, "synthetic/room/t00"
    s = loop_sequence(n, 0, loops=3.0, noise=(2.0, 0.5, 0.6))
    oracle = loop_sequence(n, 0, loops=3.0, noise=(0.01, 0.5, 0.6))
    variants = {"base": {}, "effect": {}, "noise": {"compare_to": "effect"}}
    st = write_study(tmp_path, dict(variants))
    fake_run(st.folder("base"), key, s["depth"], s["intensity"], s["overlap"], 0.9, 0.95)
    fake_run(st.folder("effect"), key, s["depth"], s["intensity"], s["overlap"], 0.9, 0.95)
    fake_run(st.folder("noise"), key, oracle["depth"], s["intensity"], s["overlap"], 0.9, 0.90)
    diffs, runs = study.compare(st, EVAL, seed=3)
    rows, sm = study.judged(diffs, runs, "effect", "noise")
    assert sm["comparisons"] == len(rows) == 2 and sm["effect_larger"] == 0
    assert sm["median_abs_effect"] == 0 and sm["median_abs_noise"] > 0.2
    assert sm["val_auc_effect"] == pytest.approx(0.0) and sm["val_auc_noise"] == pytest.approx(-0.05)
    _, swapped = study.judged(diffs, runs, "noise", "effect")
    assert swapped["effect_larger"] == 2
    with pytest.raises(SynthlocError, match=r"judge\[0\] must name two variants"):
        f = tmp_path / "bad.yaml"
        f.write_text(yaml.safe_dump({"reference": "base", "variants": variants, "judge": [{"effect": "x"}]}))
        study.load_study(f)


def test_a_hand_written_reading_survives_regenerating_the_table(tmp_path):
    reading = tmp_path / "reading.md"
    reading.write_text("## Reading\n\nplanted sentence\n")
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"reference": "base", "variants": {"base": {}}, "notes": str(reading)}))
    st = study.load_study(f)
    md = study.markdown(st, pd.DataFrame(), pd.DataFrame(columns=["variant"]), "cmd")
    assert md.endswith("planted sentence\n")
    f.write_text(yaml.safe_dump({"reference": "base", "variants": {"base": {}}, "notes": str(tmp_path / "no.md")}))
    with pytest.raises(SynthlocError, match="notes file .* does not exist"):
        study.load_study(f)


def test_roles_restrict_the_compared_sequences(tmp_path):
    n, key = 150, "synthetic/room/t00"
    s = loop_sequence(n, 0, loops=3.0, noise=(2.0, 0.5, 0.6))
    f = tmp_path / "study.yaml"
    variants = {"base": {}, "other": {"set": {"seed": 1}}}
    for roles, compared in ((["evaluation"], 1), (["calibration"], 0)):
        f.write_text(
            yaml.safe_dump({"workdir": str(tmp_path / "w"), "reference": "base", "variants": variants, "roles": roles})
        )
        st = study.load_study(f)
        if compared:
            for name in variants:
                fake_run(st.folder(name), key, s["depth"], s["intensity"], s["overlap"])
        diffs, _ = study.compare(st, EVAL, seed=3)
        assert (len(diffs) > 0) == bool(compared), roles  # fake_run's only sequence has the evaluation role
    f.write_text(yaml.safe_dump({"reference": "base", "variants": variants, "roles": ["test"]}))
    with pytest.raises(SynthlocError, match="roles must be a non-empty list of calibration, evaluation"):
        study.load_study(f)


def test_check_validates_every_variant_config_naming_the_variant(tmp_path):
    st = write_study(tmp_path, {"base": {}, "fine": {"set": {"siamese.loss": "triplet"}}})
    lines = study.check_study(st)
    assert lines[0].startswith("base: ok") and "triplet loss" in lines[1]
    bad = write_study(tmp_path, {"base": {}, "alex_imagenet": {"set": {"siamese.init": "imagenet"}}})
    with pytest.raises(SynthlocError, match=r"variant 'alex_imagenet': config key siamese\.init"):
        study.check_study(bad)
    typo = write_study(tmp_path, {"base": {}, "typo": {"set": {"siamese.los": "triplet"}}})
    with pytest.raises(SynthlocError, match="variant 'typo'"):
        study.check_study(typo)


def test_the_training_study_file_is_valid():
    st = study.load_study(study.ROOT / "config" / "study_training.yaml")
    assert st.roles == ["calibration"], "the training study must choose on calibration, never on evaluation"
    lines = study.check_study(st)
    assert len(lines) == len(st.variants) and all(": ok" in line for line in lines)
