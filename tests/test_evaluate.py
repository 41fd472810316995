"""Place-recognition evaluation: PR/F1 against scikit-learn and by hand, AP, full-precision recall, Recall@N,
oracle scores in both protocols, joint scoring, and the job end to end (block-bootstrap intervals, paired
differences, baselines) on synthetic sequences."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from conftest import loop_sequence
from sklearn.metrics import average_precision_score, f1_score, precision_score, recall_score

from synthloc import evaluate as ev
from synthloc import metrics as mt
from synthloc import pairs, protocols
from synthloc.contracts import descriptors as descriptor_files
from synthloc.utils import SynthlocError


def random_case(n=400, seed=0):
    g = np.random.default_rng(seed)
    y = g.random(n) < 0.3
    s = np.round(y * 0.8 + g.normal(0, 0.6, n), 2)  # rounded: plenty of ties
    return s, y


def test_pr_matches_sklearn_at_the_same_thresholds():
    s, y = random_case()
    t = mt.thresholds(s, 25)
    assert t[0] == s.min() and t[-1] == s.max() and len(t) == 25
    curve = mt.pr_at(s, y, t)
    for _, r in curve.iterrows():
        pred = s >= r["threshold"]
        assert r["n_predicted"] == pred.sum()
        assert r["precision"] == pytest.approx(precision_score(y, pred))
        assert r["recall"] == pytest.approx(recall_score(y, pred))
        assert r["f1"] == pytest.approx(f1_score(y, pred))
    assert mt.average_precision(s, y) == pytest.approx(average_precision_score(y, s))


def test_hand_computed_case():
    # scores 0.9 0.8 0.7 0.6 0.5 with labels 1 0 1 1 0; P = 3
    s = np.array([0.5, 0.9, 0.6, 0.8, 0.7])
    y = np.array([0, 1, 1, 0, 1], bool)
    c = mt.pr_at(s, y, np.array([1.0, 0.85, 0.65, 0.55]))
    assert c["threshold"].tolist() == [0.85, 0.65, 0.55]  # t = 1.0 predicts nothing: skipped
    np.testing.assert_allclose(c["precision"], [1, 2 / 3, 3 / 4])
    np.testing.assert_allclose(c["recall"], [1 / 3, 2 / 3, 1])
    np.testing.assert_allclose(c["f1"], [0.5, 2 / 3, 6 / 7])
    best = mt.best_f1(c)
    assert best["threshold"] == 0.55 and best["f1"] == pytest.approx(6 / 7)
    # AP = 1/3 * 1 + 1/3 * 2/3 + 1/3 * 3/4
    assert mt.average_precision(s, y) == pytest.approx((1 + 2 / 3 + 3 / 4) / 3)
    # only the top score is surely positive: recall 1/3 at 100 % precision
    assert mt.recall_at_full_precision(s, y) == pytest.approx(1 / 3)
    assert mt.f1_at_threshold(s, y, 0.55) == pytest.approx(6 / 7)
    assert mt.f1_at_threshold(s, y, 2.0) == 0.0


def test_recall_at_full_precision_exact_over_distinct_scores():
    # a tie between the top positive and a negative: no threshold gives precision 1 above it
    s = np.array([0.9, 0.9, 0.8, 0.7])
    y = np.array([1, 0, 1, 1], bool)
    assert mt.recall_at_full_precision(s, y) == 0.0
    y2 = np.array([1, 1, 1, 0], bool)
    assert mt.recall_at_full_precision(s, y2) == 1.0
    # all pairs positive: the floor is 1 and everything is precise
    assert mt.recall_at_full_precision(s, np.ones(4, bool)) == 1.0
    assert np.isnan(mt.recall_at_full_precision(s, np.zeros(4, bool)))


def test_recall_at_n_hand_made():
    n = 8
    O = np.eye(n)
    O[0, 7] = O[7, 0] = 0.6  # the loop: frame 0 revisited at 7
    O[1, 7] = O[7, 1] = 0.35
    S = -np.abs(np.subtract.outer(np.arange(n), np.arange(n))).astype(float)  # near frames look alike
    S[0, 7] = S[7, 0] = -100.0  # the true revisit ranks last for frame 0 ...
    S[0, 4] = S[4, 0] = 5.0  # ... behind a false match
    S[1, 7] = S[7, 1] = 10.0
    r = mt.recall_at_n(S, O, [1, 2], window=2, positive=0.3)
    # queries with a positive beyond 2 frames: 0 (7), 1 (7), 7 (0 and 1); the rest excluded
    assert r["n_queries"] == 3 and r["n_queries_excluded"] == 5
    # 0: candidates 3..7, best 4 (miss), then 3 (miss) -> miss at 1 and 2; 1: best 7 -> hit
    # 7: candidates 0..4, best 1 (hit)
    assert r["recall_at_1"] == pytest.approx(2 / 3) and r["recall_at_2"] == pytest.approx(2 / 3)
    r = mt.recall_at_n(S, O, [5], window=2, positive=0.3)
    assert r["recall_at_5"] == 1.0  # frame 0's five candidates include 7


def test_scoring_monotone_in_predicted_overlap():
    g = np.random.default_rng(4)
    D, I = g.uniform(0, 1.4, (12, 12)), g.uniform(0, 1.4, (12, 12))
    D, I = (D + D.T) / 2, (I + I.T) / 2
    model = {"terms": ["Intercept", "I", "D:I"], "MM": {"Intercept": 0.9, "I": -0.5, "D:I": -0.1}}
    seq = ev.SequenceData(
        "a/b", "evaluation", "procedural synthetic", {"Depth": D, "Intensity": I}, np.eye(12), np.arange(12) / 3.0
    )
    m = ev.Method("Joint-MM (I + D:I)", "overlap", model="I + D:I", estimator="MM")
    S = ev.similarity(seq, m, {"I + D:I": model})
    np.testing.assert_allclose(S, 0.9 - 0.5 * I - 0.1 * D * I)
    i, j = pairs.pair_index(12)
    sc = S[i, j]
    for t in mt.thresholds(sc, 20):
        pos = sc >= t
        assert pos[np.argmax(sc)] and (not pos.any() or sc[pos].min() >= sc[~pos].max(initial=-np.inf))
    md = ev.Method("Depth", "distance")
    np.testing.assert_array_equal(ev.similarity(seq, md, None), -D)
    assert ev.to_natural(md, -0.25) == 0.25 and ev.to_natural(m, 0.4) == 0.4
    # Time: the frame-index baseline, in seconds
    T = ev.similarity(seq, ev.Method("Time", "time"), None)
    assert T[0, 3] == pytest.approx(-1.0) and T[5, 5] == 0


@pytest.mark.parametrize("protocol", protocols.PROTOCOLS)
def test_an_oracle_score_is_perfect_in_both_protocols(protocol):
    """The overlap itself as the score: best F1 = 1 with thresholds at every distinct score, >= 0.99 on the grid."""
    s = loop_sequence(60, 0)
    O, t = s["overlap"].astype(np.float64), np.arange(60) / 3.0
    i, j = protocols.pair_index(60)
    keep = protocols.pair_mask(protocol, i, j, t, 2.0)
    sc, y = O[i[keep], j[keep]], O[i[keep], j[keep]] >= 0.3
    assert 0 < y.mean() < 1
    exact = mt.best_f1(mt.pr_at(sc, y, np.unique(sc)))["f1"]
    grid = mt.best_f1(mt.pr_at(sc, y, mt.thresholds(sc, 100)))["f1"]
    assert exact == 1.0 and grid >= 0.99
    assert mt.average_precision(sc, y) == pytest.approx(1.0)


def write(tmp_path, key, seed, n=48):
    """A looping sequence's descriptors (every method of the evaluation), overlap, meta and frames.csv."""
    folder = tmp_path / key
    folder.mkdir(parents=True)
    out = {}
    data = loop_sequence(n, seed)
    g = np.random.default_rng(seed + 100)
    data.update(
        depth_untrained=g.normal(size=(n, 16)).astype(np.float32),
        hha_thumbnail=data["thumbnail"] + g.normal(0, 0.5, data["thumbnail"].shape).astype(np.float32),
        orb_bow=data["intensity"],
        intensity_imagenet=data["intensity"] + g.normal(0, 0.3, data["intensity"].shape).astype(np.float32),
    )
    for k, v in data.items():
        out[k] = str(folder / f"{k}.npy")
        np.save(out[k], v)
    out["meta"] = str(folder / "meta.yaml")
    (folder / "meta.yaml").write_text("intensity_network: Siamese RGB (synthetic)\n")
    out["frames"] = str(folder / "frames.csv")
    pd.DataFrame({"index": range(n), "timestamp": np.arange(n) / 3.0}).to_csv(out["frames"], index=False)
    return out


MODELS = {
    "models": {
        "I + D:I": {
            "slug": "I_DxI",
            "terms": ["Intercept", "I", "D:I"],
            "intensity": "Intensity",  # the method its I term was fitted on (contracts.joint_models requires it)
            "OLS": {"Intercept": 1.0, "I": -0.6, "D:I": -0.1},
            "MM": {"Intercept": 1.1, "I": -0.7, "D:I": -0.05},
        }
    }
}


def run(tmp_path, seqs, gap=2.0, models=True, **eval_cfg):
    keys = list(seqs)
    mj = tmp_path / "models.json"
    mj.write_text(json.dumps(MODELS))
    gj = tmp_path / "gap.json"
    gj.write_text(json.dumps({"gap_s": gap}))
    desc = {m: [seqs[k][1][stem] for k in keys] for m, stem in ev.DESCRIPTORS.items()}
    names = ("fscores", "differences", "summary", "gap_curve", "pr", "pr_png", "fig2", "fig2_all", "gap_png")
    out = {k: str(tmp_path / "eval" / f"{k}.{'png' if k.endswith(('png', '2', 'all')) else 'csv'}") for k in names}
    cfg = {"thresholds": 30, "n_bootstrap": 60, "block_s": 1.0, **eval_cfg}
    ev.run_job(
        keys,
        [seqs[k][0] for k in keys],
        [seqs[k][2] for k in keys],
        desc,
        [seqs[k][1]["overlap"] for k in keys],
        [seqs[k][1]["frames"] for k in keys],
        [seqs[k][1]["meta"] for k in keys],
        [None] * len(keys),
        str(mj) if models else None,
        str(gj),
        cfg,
        3,
        out,
    )
    return out


def test_evaluation_job_end_to_end(tmp_path):
    seqs = {
        "room/t00": ("calibration", write(tmp_path, "room/t00", 1), "procedural synthetic"),
        "room/t01": ("evaluation", write(tmp_path, "room/t01", 2), "procedural synthetic"),
        "icl/kt0": ("evaluation", write(tmp_path, "icl/kt0", 3, n=40), "benchmark synthetic (simulated sensor noise)"),
    }
    out = run(tmp_path, seqs)
    fs = pd.read_csv(out["fscores"])
    methods = set(ev.DESCRIPTORS) | {"Time", "Joint-OLS (I + D:I)", "Joint-MM (I + D:I)"}
    assert set(fs["method"]) == methods and len(fs) == 3 * 2 * len(methods)
    assert set(fs["protocol"]) == {"revisit", "all_pairs"}
    # the revisit protocol keeps exactly the pairs more than the gap apart (2 s = 6 frames at 3 Hz)
    n = 48
    i, j = protocols.pair_index(n)
    rv = fs[(fs["key"] == "room/t01") & (fs["protocol"] == "revisit")]
    ap = fs[(fs["key"] == "room/t01") & (fs["protocol"] == "all_pairs")]
    assert (rv["n_pairs"] == int(((j - i) / 3.0 > 2.0).sum())).all() and (
        ap["n_pairs"] == int(((j - i) >= 2).sum())
    ).all()
    p = fs["positive_rate"]
    np.testing.assert_allclose(fs["floor_f1"], 2 * p / (1 + p), rtol=1e-6)
    # intervals from the block bootstrap (48 frames, 1 s blocks = 3 frames: 16 blocks) bracket the estimate
    ok = fs["best_f1_low"].notna()
    assert (
        ok.all()
        and (fs["best_f1_low"] <= fs["best_f1"] + 1e-9).all()
        and (fs["best_f1"] <= fs["best_f1_high"] + 1e-9).all()
    )
    assert (fs["block_frames"] == 3).all()
    cal = fs[fs["role"] == "calibration"]
    np.testing.assert_allclose(cal["f1_at_calibration_threshold"], cal["best_f1"], rtol=1e-6)
    # the descriptors embed the loop: intensity beats Time in the revisit protocol, with an interval above 0
    d = pd.read_csv(out["differences"])
    it = d[(d["comparison"] == "Intensity - Time") & (d["protocol"] == "revisit") & (d["metric"] == "best_f1")]
    assert (it["diff"] > 0).all() and it.loc[it["role"] == "evaluation", "win"].all()
    # a random descriptor (Depth-untrained here) does not beat the loop-aware Depth
    du = d[(d["comparison"] == "Depth - Depth-untrained") & (d["metric"] == "average_precision")]
    assert (du["diff"] > 0).all()
    sm = pd.read_csv(out["summary"])
    row = sm[(sm["comparison"] == "Intensity - Time") & (sm["metric"] == "best_f1") & (sm["protocol"] == "revisit")]
    assert set(row["group"]) == {"synthetic", "benchmark / real"} and (row["wins"] == 1).all()
    assert np.allclose(row["expected_false_wins"], 0.025)
    gc = pd.read_csv(out["gap_curve"])
    assert set(gc["method"]) == methods and gc["gap_s"].min() == 0
    for f in ("pr_png", "fig2", "fig2_all", "gap_png"):
        assert open(out[f], "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    first = open(out["fscores"]).read() + open(out["differences"]).read()
    run(tmp_path, seqs)  # rerun: identical tables (seeded block bootstrap)
    assert open(out["fscores"]).read() + open(out["differences"]).read() == first


def test_short_sequences_get_no_interval_and_say_why(tmp_path):
    seqs = {"a/b": ("evaluation", write(tmp_path, "a/b", 1, n=30), "real sensor")}
    fs = pd.read_csv(run(tmp_path, seqs, models=False, block_s=2.0)["fscores"])  # 30 frames / 6 = 5 blocks
    assert fs["best_f1_low"].isna().all() and fs["best_f1_note"].str.contains("< 8 blocks").all()
    assert not any(m.startswith("Joint") for m in fs["method"])


def test_bad_inputs_are_named(tmp_path):
    s = write(tmp_path, "a/b", 1)
    with pytest.raises(SynthlocError, match="none or mismatched"):
        ev.run_job([], [], [], {}, [], [], [], [], None, "g.json", {}, 0, {})
    pd.DataFrame({"index": range(10), "timestamp": np.arange(10.0)}).to_csv(s["frames"], index=False)
    with pytest.raises(SynthlocError, match=r"frames\.csv: 10 frames, but the overlap matrix has 48"):
        descriptor_files.read_timestamps(s["frames"], 48)


def test_planted_answers_through_the_whole_evaluation():
    """An oracle descriptor (distance 1 - O) must score ~1 in both protocols and win against Time with an interval;
    a random descriptor's AP interval must hold the positive rate (chance); Time on a loop stays above the floor in
    the revisit protocol, because positives come back each loop."""
    s = loop_sequence(96, 0, loops=3.0)
    O = s["overlap"].astype(np.float64)
    g = np.random.default_rng(1)
    R = g.normal(size=(96, 8))
    dist = {"Depth": 1.0 - O, "Intensity": pairs.distance_matrix(R)}
    seq = ev.SequenceData("a/b", "evaluation", "procedural synthetic", dist, O, np.arange(96) / 3.0)
    st = ev.EvalSettings.from_config({"n_bootstrap": 100, "block_s": 1.0}, gap_s=2.0, seed=0)
    methods = ev.methods_for(seq, None)
    sims = {m.name: ev.similarity(seq, m, None) for m in methods}
    rows, _, diffs = ev.evaluate_sequence(seq, methods, sims, st, {})
    fs, d = pd.DataFrame(rows).set_index(["protocol", "method"]), pd.DataFrame(diffs)
    for protocol in protocols.PROTOCOLS:
        oracle, rnd = fs.loc[(protocol, "Depth")], fs.loc[(protocol, "Intensity")]
        assert oracle["best_f1"] >= 0.99 and oracle["average_precision"] == pytest.approx(1.0)
        assert oracle["recall_at_1"] == 1.0
        assert rnd["average_precision_low"] <= rnd["positive_rate"] <= rnd["average_precision_high"]
        win = d[(d["protocol"] == protocol) & (d["metric"] == "average_precision")].set_index("comparison")
        assert win.loc["Depth - Time", "win"] and win.loc["Depth - Time", "low"] > 0
    t = fs.loc[("revisit", "Time")]
    assert t["best_f1"] > t["floor_f1"] + 0.02  # a constant (floor-level) score fails this


def test_intensity_imagenet_is_compared_with_intensity_thumbnail_and_depth():
    """With Intensity-ImageNet present: it minus Intensity and minus Thumbnail, and Depth minus it, are paired
    differences (a planted oracle Intensity-ImageNet wins against a random Intensity); without it, none."""
    s = loop_sequence(96, 0, loops=3.0)
    O = s["overlap"].astype(np.float64)
    R = np.random.default_rng(2).normal(size=(96, 8))
    dist = {
        "Depth": pairs.distance_matrix(R),
        "Thumbnail": pairs.distance_matrix(R[:, :4]),
        "Intensity": pairs.distance_matrix(R[:, 4:]),
        "Intensity-ImageNet": 1.0 - O,
    }
    seq = ev.SequenceData("a/b", "evaluation", "procedural synthetic", dist, O, np.arange(96) / 3.0)
    methods = ev.methods_for(seq, None)
    assert [m.name for m in methods][:4] == ["Depth", "Thumbnail", "Intensity", "Intensity-ImageNet"]
    comps = ev.comparisons(methods)
    added = [("Intensity-ImageNet", "Intensity"), ("Intensity-ImageNet", "Thumbnail"), ("Depth", "Intensity-ImageNet")]
    assert all(c in comps for c in added)
    st = ev.EvalSettings.from_config({"n_bootstrap": 100, "block_s": 1.0}, gap_s=2.0, seed=0)
    _, _, diffs = ev.evaluate_sequence(seq, methods, {m.name: ev.similarity(seq, m, None) for m in methods}, st, {})
    d = pd.DataFrame(diffs)
    d = d[(d["protocol"] == "revisit") & (d["metric"] == "average_precision")].set_index("comparison")
    assert d.loc["Intensity-ImageNet - Intensity", "win"] and d.loc["Depth - Intensity-ImageNet", "loss"]
    assert ev.label_of(methods[3], "x").startswith("Intensity-ImageNet (EfficientNet-Lite0")
    without = [m for m in methods if m.name != "Intensity-ImageNet"]
    assert not [c for c in ev.comparisons(without) if "Intensity-ImageNet" in c]


# -- the joint model's intensity term (joint.intensity) ----------------------------------------------------------
def imagenet_planted(tmp_path, name, n, seed):
    """Frames on a loop whose overlap falls with the angle apart: intensity_imagenet.npy embeds the angle (it
    predicts overlap), intensity.npy and depth.npy are noise, so a joint model that reads the wrong intensity
    file explains nothing and ranks pairs at chance."""
    g = np.random.default_rng(seed)
    a = np.sort(g.uniform(0, 6 * np.pi, n))
    gap = np.abs(np.angle(np.exp(1j * (a[:, None] - a[None, :]))))
    O = np.clip(1 - gap / 1.0, 0, 1)
    files = {
        "depth": g.normal(size=(n, 8)),
        "intensity": g.normal(size=(n, 8)),
        "intensity_imagenet": np.column_stack([np.cos(a), np.sin(a), g.normal(0, 0.05, (n, 6))]),
        "overlap": O,
    }
    folder = tmp_path / name
    folder.mkdir(parents=True)
    out = {}
    for k, v in files.items():
        out[k] = str(folder / f"{k}.npy")
        np.save(out[k], v.astype(np.float64 if k == "overlap" else np.float32))
    out["frames"] = str(folder / "frames.csv")
    pd.DataFrame({"index": range(n), "timestamp": np.arange(n) / 3.0}).to_csv(out["frames"], index=False)
    return out


def fit_planted(tmp_path, cal, intensity: str) -> dict:
    """The joint stage as the workflow runs it with joint.intensity = `intensity`: fits of O ~ I and
    O ~ D + I + D:I on the calibration sequence's `intensity`.npy, then models.json; returns the summaries."""
    from synthloc import joint
    from synthloc.joint import summary as joint_summary
    from synthloc.schema import complete

    J = complete({}, "joint")
    mm = {k: J[k] for k in ("efficiency", "breakdown_point")}
    kw = dict(n_bootstrap=8, bootstrap_pairs=600, positive_overlap=0.3, seed=3, block_s=2.0)
    out = tmp_path / f"joint_{intensity}"
    fits = []
    for text in ("I", "D + I + D:I"):
        f = str(out / f"{joint.parse_formula(text).slug}.csv")
        files = [[cal["depth"]], [cal[intensity]], [cal["overlap"]]]
        joint.fit_model_job(text, *files, ["x/cal"], f, frames=[cal["frames"]], **kw, **mm)
        fits.append(f)
    names = [str(out / n) for n in ("coefficients.csv", "model_comparison.csv", "models.json")]
    joint_summary.summarise_job(
        fits,
        *names,
        eval_models=["D + I + D:I"],
        intensity=intensity,
        alpha=J["alpha"],
        ci=J["ci"],
        calibration=["x/cal"],
        pair_files=([cal["depth"]], [cal[intensity]], [cal["overlap"]]),
        frames=[cal["frames"]],
        **kw,
        **mm,
    )
    return {"coefs": pd.read_csv(names[0]), "comp": pd.read_csv(names[1]), "models": names[2]}


def test_the_joint_model_reads_the_intensity_joint_intensity_names(tmp_path):
    """joint.intensity intensity_imagenet: the planted informative intensity_imagenet.npy gives O ~ I a high R^2
    and a negative I coefficient (intensity.npy, noise, gives none: the control shows the data tell the files
    apart); models.json names it; the evaluation scores the joint model with Intensity-ImageNet's distances (AP
    near the oracle's, not chance), labels say so, and the paper's comparisons exist with intervals."""
    from synthloc.contracts import joint_models

    cal = imagenet_planted(tmp_path, "x/cal", 90, 1)
    good, noise = fit_planted(tmp_path, cal, "intensity_imagenet"), fit_planted(tmp_path, cal, "intensity")
    r2 = {
        k: r["comp"].set_index(["model", "estimator"]).loc[("I", "OLS"), "adj_r2_mean"]
        for k, r in (("good", good), ("noise", noise))
    }
    assert r2["good"] > 0.5 and r2["noise"] < 0.1
    c = good["coefs"].set_index(["model", "estimator", "term"]).sort_index().loc[("D + I + D:I", "MM")]
    assert c.loc["I", "ci_high"] < 0 and c.loc["I", "mean"] < -0.2
    doc = json.loads(open(good["models"]).read())
    assert doc["intensity"] == {"file": "intensity_imagenet.npy", "method": "Intensity-ImageNet"}
    models = joint_models.read(good["models"])["models"]
    assert models["D + I + D:I"]["intensity"] == "Intensity-ImageNet"
    assert joint_models.read(noise["models"])["models"]["D + I + D:I"]["intensity"] == "Intensity"

    e = imagenet_planted(tmp_path, "x/ev", 96, 2)
    descriptors = {"Depth": e["depth"], "Intensity": e["intensity"], "Intensity-ImageNet": e["intensity_imagenet"]}
    seq = ev.load_sequence("x/ev", "evaluation", "procedural synthetic", descriptors, e["overlap"], e["frames"])
    methods = ev.methods_for(seq, models)
    jm = next(m for m in methods if m.name == "Joint-MM (D + I + D:I)")
    assert jm.intensity == "Intensity-ImageNet"
    assert ev.label_of(jm, "x") == "Joint-MM (D + I + D:I), I = Intensity-ImageNet"
    st = ev.EvalSettings.from_config({"n_bootstrap": 100, "block_s": 2.0}, gap_s=2.0, seed=0)
    rows, _, diffs = ev.evaluate_sequence(
        seq, methods, {m.name: ev.similarity(seq, m, models) for m in methods}, st, {}
    )
    fs = pd.DataFrame(rows).set_index(["protocol", "method"])
    ap = fs["average_precision"]
    for protocol in protocols.PROTOCOLS:
        p = fs.loc[(protocol, "Depth"), "positive_rate"]
        assert ap[(protocol, "Joint-MM (D + I + D:I)")] > 0.9 > p + 0.3  # reading intensity.npy gives ~p
        assert abs(ap[(protocol, "Joint-MM (D + I + D:I)")] - ap[(protocol, "Intensity-ImageNet")]) < 0.05
    d = pd.DataFrame(diffs)
    comps = set(d["comparison"])
    assert {"Joint-MM (D + I + D:I) - Intensity-ImageNet", "Joint-OLS (D + I + D:I) - Intensity-ImageNet"} <= comps
    assert "Depth - Intensity-ImageNet" in comps and "Joint-MM (D + I + D:I) - Intensity" not in comps
    claim = d[d["claim"]]
    assert set(claim["comparison"]) == {
        "Joint-MM (D + I + D:I) - Intensity-ImageNet",
        "Joint-OLS (D + I + D:I) - Intensity-ImageNet",
        "Depth - Intensity-ImageNet",
    }
    assert np.isfinite(claim["low"]).all() and np.isfinite(claim["high"]).all()
    depth = claim[(claim["comparison"] == "Depth - Intensity-ImageNet") & (claim["metric"] == "average_precision")]
    assert depth["loss"].all()  # noise depth against the informative intensity, both protocols


def test_a_joint_model_without_its_intensity_descriptor_or_files_is_refused(tmp_path):
    """A sequence without the descriptor models.json's I term names, and a summary whose calibration files are
    not joint.intensity's, are errors naming what is missing (not a silent score with another file)."""
    from synthloc.contracts import joint_models
    from synthloc.joint import summary as joint_summary

    cal = imagenet_planted(tmp_path, "x/cal", 60, 1)
    good = fit_planted(tmp_path, cal, "intensity_imagenet")
    models = joint_models.read(good["models"])["models"]
    seq = ev.load_sequence(
        "x/cal",
        "evaluation",
        "procedural synthetic",
        {"Depth": cal["depth"], "Intensity": cal["intensity"]},
        cal["overlap"],
        cal["frames"],
    )
    with pytest.raises(SynthlocError, match=r"x/cal: joint model D \+ I \+ D:I .* no Intensity-ImageNet descriptor"):
        ev.methods_for(seq, models)
    with pytest.raises(SynthlocError, match="joint.intensity is intensity but .*intensity_imagenet.npy"):
        joint_summary.summarise_job(
            [str(tmp_path / "joint_intensity_imagenet" / "I.csv")],
            *(str(tmp_path / "bad" / n) for n in ("c.csv", "m.csv", "m.json")),
            eval_models=["I"],
            intensity="intensity",
            alpha=0.05,
            ci=0.95,
            efficiency=0.95,
            breakdown_point=0.5,
            n_bootstrap=2,
            bootstrap_pairs=100,
            positive_overlap=0.3,
            seed=1,
            calibration=["x/cal"],
            pair_files=([cal["depth"]], [cal["intensity_imagenet"]], [cal["overlap"]]),
        )
    assert not (tmp_path / "bad").exists()  # nothing half-written


def test_fig2_shows_the_claim_comparisons_below_the_bars(tmp_path):
    """With the claim rows in the paired differences, Fig. 2 gets a second panel (a taller image); without, none;
    the panel shows every sequence's difference, win or not, the OLS joint models left to the tables."""
    import matplotlib.image as mpimg

    from synthloc.eval_figures import _claim_rows, plot_fig2

    keys = ["a/s1", "a/s2"]
    fs = pd.DataFrame(
        [
            {"key": k, "role": "evaluation", "protocol": "revisit", "method": m, "label": m, "best_f1": 0.5}
            | {"best_f1_low": 0.4, "best_f1_high": 0.6, "floor_f1": 0.3}
            for k in keys
            for m in ("Depth", "Intensity-ImageNet", "Joint-MM (D + I + D:I)")
        ]
    )
    comps = [("Depth", "Intensity-ImageNet"), ("Joint-MM (D + I + D:I)", "Intensity-ImageNet")]
    comps += [("Joint-OLS (D + I + D:I)", "Intensity-ImageNet"), ("Depth", "Time")]
    diffs = pd.DataFrame(
        [
            {"key": k, "protocol": "revisit", "metric": "best_f1", "comparison": f"{a} - {b}", "method": a}
            | {"baseline": b, "claim": ev.is_claim(a, b), "diff": 0.1, "low": -0.05, "high": 0.2}
            | {"win": False, "loss": False}
            for k in keys
            for a, b in comps
        ]
    )
    rows = _claim_rows(diffs, "revisit", keys)
    assert set(rows["comparison"]) == {"Depth - Intensity-ImageNet", "Joint-MM (D + I + D:I) - Intensity-ImageNet"}
    assert len(rows) == 4  # both sequences, no win needed
    plot_fig2(fs, tmp_path / "with.png", diffs=diffs)
    plot_fig2(fs, tmp_path / "without.png")
    plot_fig2(fs, tmp_path / "other.png", diffs=diffs.assign(claim=False))
    h = {n: mpimg.imread(tmp_path / f"{n}.png").shape[0] for n in ("with", "without", "other")}
    assert h["with"] > 1.5 * h["without"] and h["other"] == h["without"]
