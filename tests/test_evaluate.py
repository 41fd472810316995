"""Place-recognition evaluation: PR/F1 against scikit-learn and by hand, AP, full-precision recall, Recall@N,
bootstrap intervals, joint scoring, and the job end to end on synthetic sequences."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from conftest import loop_sequence
from sklearn.metrics import average_precision_score, f1_score, precision_score, recall_score

from synthloc import evaluate as ev
from synthloc import pairs
from synthloc.utils import SynthlocError


def random_case(n=400, seed=0):
    g = np.random.default_rng(seed)
    y = g.random(n) < 0.3
    s = np.round(y * 0.8 + g.normal(0, 0.6, n), 2)  # rounded: plenty of ties
    return s, y


def test_pr_matches_sklearn_at_the_same_thresholds():
    s, y = random_case()
    t = ev.thresholds(s, 25)
    assert t[0] == s.min() and t[-1] == s.max() and len(t) == 25
    curve = ev.pr_at(s, y, t)
    for _, r in curve.iterrows():
        pred = s >= r["threshold"]
        assert r["n_predicted"] == pred.sum()
        assert r["precision"] == pytest.approx(precision_score(y, pred))
        assert r["recall"] == pytest.approx(recall_score(y, pred))
        assert r["f1"] == pytest.approx(f1_score(y, pred))
    assert ev.average_precision(s, y) == pytest.approx(average_precision_score(y, s))


def test_hand_computed_case():
    # scores 0.9 0.8 0.7 0.6 0.5 with labels 1 0 1 1 0; P = 3
    s = np.array([0.5, 0.9, 0.6, 0.8, 0.7])
    y = np.array([0, 1, 1, 0, 1], bool)
    c = ev.pr_at(s, y, np.array([1.0, 0.85, 0.65, 0.55]))
    assert c["threshold"].tolist() == [0.85, 0.65, 0.55]  # t = 1.0 predicts nothing: skipped
    np.testing.assert_allclose(c["precision"], [1, 2 / 3, 3 / 4])
    np.testing.assert_allclose(c["recall"], [1 / 3, 2 / 3, 1])
    np.testing.assert_allclose(c["f1"], [0.5, 2 / 3, 6 / 7])
    best = ev.best_f1(c)
    assert best["threshold"] == 0.55 and best["f1"] == pytest.approx(6 / 7)
    # AP = 1/3 * 1 + 1/3 * 2/3 + 1/3 * 3/4
    assert ev.average_precision(s, y) == pytest.approx((1 + 2 / 3 + 3 / 4) / 3)
    # only the top score is surely positive: recall 1/3 at 100 % precision
    assert ev.recall_at_full_precision(s, y) == pytest.approx(1 / 3)
    assert ev.f1_at_threshold(s, y, 0.55) == pytest.approx(6 / 7)
    assert ev.f1_at_threshold(s, y, 2.0) == 0.0


def test_recall_at_full_precision_exact_over_distinct_scores():
    # a tie between the top positive and a negative: no threshold gives precision 1 above it
    s = np.array([0.9, 0.9, 0.8, 0.7])
    y = np.array([1, 0, 1, 1], bool)
    assert ev.recall_at_full_precision(s, y) == 0.0
    y2 = np.array([1, 1, 1, 0], bool)
    assert ev.recall_at_full_precision(s, y2) == 1.0
    # all pairs positive: the floor is 1 and everything is precise
    assert ev.recall_at_full_precision(s, np.ones(4, bool)) == 1.0
    assert np.isnan(ev.recall_at_full_precision(s, np.zeros(4, bool)))


def test_recall_at_n_hand_made():
    n = 8
    O = np.eye(n)
    O[0, 7] = O[7, 0] = 0.6  # the loop: frame 0 revisited at 7
    O[1, 7] = O[7, 1] = 0.35
    S = -np.abs(np.subtract.outer(np.arange(n), np.arange(n))).astype(float)  # near frames look alike
    S[0, 7] = S[7, 0] = -100.0  # the true revisit ranks last for frame 0 ...
    S[0, 4] = S[4, 0] = 5.0  # ... behind a false match
    S[1, 7] = S[7, 1] = 10.0
    r = ev.recall_at_n(S, O, [1, 2], window=2, positive=0.3)
    # queries with a positive beyond 2 frames: 0 (7), 1 (7), 7 (0 and 1); the rest excluded
    assert r["n_queries"] == 3 and r["n_queries_excluded"] == 5
    # 0: candidates 3..7, best 4 (miss), then 3 (miss) -> miss at 1 and 2; 1: best 7 -> hit
    # 7: candidates 0..4, best 1 (hit)
    assert r["recall_at_1"] == pytest.approx(2 / 3) and r["recall_at_2"] == pytest.approx(2 / 3)
    r = ev.recall_at_n(S, O, [5], window=2, positive=0.3)
    assert r["recall_at_5"] == 1.0  # frame 0's five candidates include 7


def test_scoring_monotone_in_predicted_overlap():
    g = np.random.default_rng(4)
    D, I = g.uniform(0, 1.4, (12, 12)), g.uniform(0, 1.4, (12, 12))
    D, I = (D + D.T) / 2, (I + I.T) / 2
    model = {"terms": ["Intercept", "I", "D:I"], "MM": {"Intercept": 0.9, "I": -0.5, "D:I": -0.1}}
    seq = ev.SequenceData("a/b", "evaluation", {"Depth": D, "Intensity": I, "Thumbnail": I}, np.eye(12))
    m = ev.Method("Joint-MM (I + D:I)", "overlap", model="I + D:I", estimator="MM")
    S = ev.similarity(seq, m, {"I + D:I": model})
    pred = 0.9 - 0.5 * I - 0.1 * D * I
    np.testing.assert_allclose(S, pred)
    # a pair with higher predicted overlap is positive at every threshold where a lower one is
    i, j = pairs.pair_index(12)
    sc = S[i, j]
    for t in ev.thresholds(sc, 20):
        pos = sc >= t
        assert pos[np.argmax(sc)] and (not pos.any() or sc[pos].min() >= sc[~pos].max(initial=-np.inf))
    # distance methods: smaller distance = more similar, thresholds reported as distances
    md = ev.Method("Depth", "distance", base="Depth")
    np.testing.assert_array_equal(ev.similarity(seq, md, None), -D)
    assert ev.to_natural(md, -0.25) == 0.25 and ev.to_natural(m, 0.4) == 0.4


def test_bootstrap_interval_seeded_and_brackets_best():
    s, y = random_case(600, 2)
    t = ev.thresholds(s, 50)
    lo, hi, reps = ev.bootstrap_best_f1(s, y, t, 300, seed=9, chunk_elems=50_000)  # several chunks
    best = ev.best_f1(ev.pr_at(s, y, t))["f1"]
    assert lo < best < hi and hi - lo < 0.2 and len(reps) == 300
    lo2, hi2, reps2 = ev.bootstrap_best_f1(s, y, t, 300, seed=9)
    np.testing.assert_array_equal(reps, reps2)  # chunking does not change the draws' result
    # one replicate by hand: resample with the same generator and recompute
    g = np.random.default_rng(9)
    srt = ev.Sorted.of(s, y)
    draw = g.integers(0, len(s), size=(300, len(s)))[0]
    rs, ry = srt.scores[draw], srt.labels[draw]
    assert reps[0] == pytest.approx(ev.best_f1(ev.pr_at(rs, ry, t))["f1"])


def write(tmp_path, key, seed, n=36):
    folder = tmp_path / key
    folder.mkdir(parents=True)
    out = {}
    for k, v in loop_sequence(n, seed).items():
        out[k] = str(folder / f"{k}.npy")
        np.save(out[k], v)
    out["meta"] = str(folder / "meta.yaml")
    (folder / "meta.yaml").write_text("intensity_network: Siamese RGB (synthetic)\n")
    return out


def test_evaluation_job_end_to_end(tmp_path):
    seqs = {
        "room/t00": ("calibration", write(tmp_path, "room/t00", 1)),
        "room/t01": ("evaluation", write(tmp_path, "room/t01", 2)),
        "tum/cab": ("evaluation", write(tmp_path, "tum/cab", 3, n=30)),
    }
    models = {
        "models": {
            "I + D:I": {
                "slug": "I_DxI",
                "terms": ["Intercept", "I", "D:I"],
                "OLS": {"Intercept": 1.0, "I": -0.6, "D:I": -0.1},
                "MM": {"Intercept": 1.1, "I": -0.7, "D:I": -0.05},
            }
        }
    }
    mj = tmp_path / "models.json"
    mj.write_text(json.dumps(models))
    keys = list(seqs)
    files = {k: [seqs[key][1][k] for key in keys] for k in ("depth", "intensity", "thumbnail", "overlap", "meta")}
    out = {
        k: str(tmp_path / "eval" / f)
        for k, f in (("fs", "fscores.csv"), ("pr", "pr_curves.csv"), ("prp", "pr_curves.png"), ("f2", "fig2.png"))
    }
    st = ev.EvalSettings(thresholds=30, n_bootstrap=50, seed=3)
    ev.run_job(
        keys,
        [seqs[k][0] for k in keys],
        files["depth"],
        files["intensity"],
        files["thumbnail"],
        files["overlap"],
        files["meta"],
        str(mj),
        out["fs"],
        out["pr"],
        out["prp"],
        out["f2"],
        st,
    )
    fs = pd.read_csv(out["fs"])
    assert len(fs) == 3 * 5
    assert set(fs["method"]) == {"Depth", "Intensity", "Thumbnail", "Joint-OLS (I + D:I)", "Joint-MM (I + D:I)"}
    assert (fs.loc[fs["method"] == "Intensity", "label"] == "Intensity (Siamese RGB (synthetic))").all()
    p = fs["positive_rate"]
    np.testing.assert_allclose(fs["floor_f1"], 2 * p / (1 + p), rtol=1e-6)
    assert (fs["best_f1"] >= fs["floor_f1"] - 1e-9).all()  # the lowest threshold is all-positive
    assert (fs["f1_ci_low"] <= fs["best_f1"] + 1e-9).all() and (fs["best_f1"] <= fs["f1_ci_high"] + 1e-9).all()
    assert fs["calibration_threshold"].notna().all()
    cal = fs[fs["role"] == "calibration"]
    np.testing.assert_allclose(cal["f1_at_calibration_threshold"], cal["best_f1"], rtol=1e-6)  # chosen there
    assert (fs["best_threshold"][fs["kind"] == "distance"] > 0).all()  # reported as distances
    assert fs["recall_at_1"].between(0, 1).all() and (fs["recall_at_5"] >= fs["recall_at_1"]).all()
    # the descriptors embed the loop: intensity is far above the floor
    ev_int = fs[(fs["method"] == "Intensity") & (fs["role"] == "evaluation")]
    assert (ev_int["best_f1"] > ev_int["floor_f1"] + 0.2).all()
    for f in ("prp", "f2"):
        assert open(out[f], "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    curves = pd.read_csv(out["pr"])
    assert set(curves["key"]) == set(keys) and curves["precision"].between(0, 1).all()
    # rerun: identical table (seeded bootstrap)
    fs1 = open(out["fs"]).read()
    ev.run_job(
        keys,
        [seqs[k][0] for k in keys],
        files["depth"],
        files["intensity"],
        files["thumbnail"],
        files["overlap"],
        files["meta"],
        str(mj),
        out["fs"],
        out["pr"],
        out["prp"],
        out["f2"],
        st,
    )
    assert open(out["fs"]).read() == fs1


def test_evaluation_without_joint_models_and_bad_inputs(tmp_path):
    s = write(tmp_path, "a/b", 1)
    out = [str(tmp_path / f) for f in ("f.csv", "p.csv", "p.png", "f2.png")]
    ev.run_job(
        ["a/b"],
        ["evaluation"],
        [s["depth"]],
        [s["intensity"]],
        [s["thumbnail"]],
        [s["overlap"]],
        [s["meta"]],
        None,
        *out,
        ev.EvalSettings(thresholds=10, n_bootstrap=5),
    )
    fs = pd.read_csv(out[0])
    assert fs["method"].tolist() == ["Depth", "Intensity", "Thumbnail"]
    assert fs["calibration_threshold"].isna().all()  # no calibration sequence
    np.save(s["thumbnail"], np.zeros((35, 12), np.float32))
    with pytest.raises(SynthlocError, match="thumbnail.npy: 35 descriptor rows"):
        ev.run_job(
            ["a/b"],
            ["evaluation"],
            [s["depth"]],
            [s["intensity"]],
            [s["thumbnail"]],
            [s["overlap"]],
            [s["meta"]],
            None,
            *out,
            ev.EvalSettings(),
        )
    with pytest.raises(SynthlocError, match="none or mismatched"):
        ev.run_job([], [], [], [], [], [], [], None, *out, ev.EvalSettings())
