"""Validation ROC-AUC with block-bootstrap intervals for study runs: a planted oracle net is found better than a
random one with an interval, an identical run differs by exactly 0, runs over other frames are not paired, and
on the smoke run the recomputed AUCs are the training log's."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from synthloc import validate_siamese as study_val
from synthloc.pairs import pair_index
from synthloc.protocols import EvalSettings

ST = EvalSettings.from_config({"positive_overlap": 0.3, "n_bootstrap": 200, "block_s": 2.0, "min_blocks": 8}, 2.0, 5)


def planted(n=90, digest="a", seed=0) -> study_val.ValTrajectory:
    """A looping trajectory's pairs (label: the frames are a whole number of loops apart, give or take 2), an
    oracle net (distance 0 for positives, 1 for negatives, plus a little noise) and a random one."""
    g = np.random.default_rng(seed)
    i, j = pair_index(n)
    lag = (j - i) % 30
    label = np.minimum(lag, 30 - lag) <= 2
    keep = (j - i) > 5
    i, j, label = i[keep], j[keep], label[keep]
    oracle = np.where(label, 0.0, 1.0) + g.normal(0, 0.2, len(i))
    rand = g.random(len(i))
    stamps = np.arange(n) / 3.0
    return study_val.ValTrajectory("room/t00", i, j, label, stamps, {"trained": oracle, "untrained": rand}, digest)


def test_an_oracle_net_beats_a_random_one_with_an_interval():
    (trained, untrained) = study_val.compare_validation([], [planted()], ST)
    assert trained["state"] == "trained" and trained["variant_auc"] > 0.95 and trained["variant_low"] > 0.9
    assert 0.35 < untrained["variant_auc"] < 0.65 and untrained["variant_low"] < 0.5 < untrained["variant_high"]
    assert trained["tmu_low"] > 0.3, "training (oracle vs random) must show as a gain with its interval"
    assert np.isnan(untrained["trained_minus_untrained"])
    assert not trained["paired"] and np.isnan(trained["diff"])


def test_identical_runs_differ_by_zero_and_other_frames_are_not_paired():
    base, same, other = planted(), planted(), planted(digest="b")
    rows = study_val.compare_validation([base], [same], ST)
    assert all(r["paired"] and r["diff"] == 0 and r["low"] == 0 == r["high"] for r in rows)
    swapped = planted()
    swapped.distance = {"trained": base.distance["untrained"], "untrained": base.distance["untrained"]}
    worse = study_val.compare_validation([base], [swapped], ST)[0]
    assert worse["paired"] and worse["high"] < 0 and worse["excludes_zero"]
    assert not any(r["paired"] for r in study_val.compare_validation([base], [other], ST))


def test_recomputed_validation_auc_is_the_training_logs(smoke_run):
    """The smoke config trains in fp32, so the fp32 recomputation must give the log's AUCs (row 0: init.pt)."""
    log = pd.read_csv(smoke_run / "results" / "models" / "siamese" / "depth" / "train_log.csv").dropna(
        subset=["val_auc"]
    )
    (v,) = study_val.validation_distances(smoke_run, "depth")
    est = study_val.auc_estimates(v, ST)
    assert len(v.i) == len(v.distance["trained"]) > 10 and v.label.any() and not v.label.all()
    assert est["trained"].point == pytest.approx(float(log["val_auc"].iloc[-1]), abs=1e-6)
    assert est["untrained"].point == pytest.approx(float(log["val_auc"].iloc[0]), abs=1e-6)


def test_validation_rows_give_each_net_its_interval_and_the_paired_gain():
    rows = study_val.validation_rows([planted()], ST)
    by = {r["state"]: r for r in rows}
    assert set(by) == {"trained", "untrained"} and list(rows[0]) == list(study_val.VALIDATION_COLUMNS)
    t, u = by["trained"], by["untrained"]
    assert t["low"] <= t["auc"] <= t["high"] and t["auc"] > 0.95 and 0.35 < u["auc"] < 0.65
    assert t["tmu_low"] > 0.3 and t["tmu_excludes_zero"] and not u["tmu_excludes_zero"]
    assert t["tmu_decided"] and 0 < t["tmu_low_mc"] < 0.05 and not u["tmu_decided"]
    same = planted()
    same.distance = {"trained": same.distance["untrained"], "untrained": same.distance["untrained"]}
    (t0,) = [r for r in study_val.validation_rows([same], ST) if r["state"] == "trained"]
    assert t0["trained_minus_untrained"] == 0 and not t0["tmu_excludes_zero"] and not t0["tmu_decided"]


def test_report_shows_the_validation_intervals(tmp_path):
    from synthloc.report.common import Doc, Inputs
    from synthloc.report.sections import section_validation

    path = tmp_path / "validation.csv"
    pd.DataFrame(study_val.validation_rows([planted()], ST)).to_csv(path, index=False)
    doc = Doc(tmp_path / "report.md")
    section_validation(doc, Inputs(nets=["depth"], siamese_validation=[str(path)]))
    text = doc.text()
    t = pd.read_csv(path).set_index("state").loc["trained"]
    assert f"{t['auc']:.3f} [{t['low']:.3f}, {t['high']:.3f}]" in text
    assert f"{t['trained_minus_untrained']:+.3f} [{t['tmu_low']:+.3f}, {t['tmu_high']:+.3f}]" in text
    assert "| decided |" in text  # training helps: the planted oracle's gain lies above 0 beyond Monte Carlo error
    rows = study_val.validation_rows([planted(n=36)], ST)  # 12 s of frames: 6 blocks, fewer than min_blocks
    pd.DataFrame(rows).to_csv(path, index=False)
    short = Doc(tmp_path / "r1.md")
    section_validation(short, Inputs(nets=["depth"], siamese_validation=[str(path)]))
    assert "(no interval: too few blocks)" in short.text() and "nan" not in short.text()
    empty = Doc(tmp_path / "r2.md")
    section_validation(empty, Inputs(nets=["depth"], siamese_validation=[str(tmp_path / "missing.csv")]))
    assert empty.text().strip() == ""


def test_a_lower_bound_within_monte_carlo_error_of_zero_is_too_close_to_call():
    """The default run's triplet net: +0.029 [+0.0002, +0.058] with 200 replicates, the bound's Monte Carlo error
    0.0017; with 10,000 replicates the interval reached -0.0015. Such a bound is not a win."""
    from synthloc.report.sections import _helps

    assert _helps({"tmu_low": 0.0002, "tmu_decided": False, "tmu_low_mc": 0.0017}).startswith("too close to call")
    assert _helps({"tmu_low": 0.02, "tmu_decided": True, "tmu_low_mc": 0.002}) == "decided"
    assert _helps({"tmu_low": -0.01, "tmu_decided": False, "tmu_low_mc": 0.002}) == "no"
    assert _helps({"tmu_low": float("nan"), "tmu_decided": False, "tmu_low_mc": float("nan")}) == "no"
