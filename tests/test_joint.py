"""The joint model: formulas, calibration pairs, balanced seeded bootstrap, OLS vs MM under outliers, the jobs.

The pair helpers are tested in test_pairs.py, the estimators against R's lmrob in test_robust.py."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from synthloc import joint, pairs
from synthloc.joint import per_sequence, robust
from synthloc.joint import summary as joint_summary
from synthloc.schema import complete
from synthloc.utils import SynthlocError, stable_seed

MM = {k: complete({}, "joint")[k] for k in ("efficiency", "breakdown_point")}  # the schema's, never restated


def synthetic_sequence(n=40, seed=0, loops=2.0):
    """Frames on a closed loop: overlap falls with angular distance; descriptors embed the angle plus noise."""
    g = np.random.default_rng(seed)
    a = np.linspace(0, 2 * np.pi * loops, n, endpoint=False)
    gap = np.abs(np.angle(np.exp(1j * (a[:, None] - a[None, :]))))
    O = np.clip(1 - gap / 1.2, 0, 1).astype(np.float32)

    def desc(scale, f):
        X = np.column_stack([np.cos(a), np.sin(a)]) * scale
        X = np.column_stack([X, g.normal(0, 0.15, (n, f - 2))])
        return (X / np.linalg.norm(X, axis=1, keepdims=True)).astype(np.float32)

    return desc(1.0, 16), desc(0.8, 24), desc(0.5, 12), O


def write_sequence(tmp_path, name, seed=0, n=40):
    d, i, t, O = synthetic_sequence(n, seed)
    folder = tmp_path / name
    folder.mkdir(parents=True)
    paths = {}
    for k, v in (("depth", d), ("intensity", i), ("thumbnail", t), ("overlap", O)):
        paths[k] = folder / f"{k}.npy"
        np.save(paths[k], v)
    paths["meta"] = folder / "meta.yaml"
    paths["meta"].write_text("intensity_network: Siamese RGB (synthetic)\n")
    return paths


# -- formulas ----------------------------------------------------------------------------------------------------
def test_formulas_canonical():
    assert joint.parse_formula("D + I + D:I").text == "D + I + D:I"
    assert joint.parse_formula("O ~ D*I").text == "D + I + D:I"
    f = joint.parse_formula("I + I:D")
    assert f.text == "I + D:I" and f.slug == "I_DxI" and f.names == ("Intercept", "I", "D:I")
    X = f.design(np.array([2.0, 3.0]), np.array([5.0, 7.0]))
    np.testing.assert_array_equal(X, [[1, 5, 10], [1, 7, 21]])
    with pytest.raises(SynthlocError, match="unknown term"):
        joint.parse_formula("D + log(I)")
    with pytest.raises(SynthlocError, match="twice"):
        joint.parse_formula("D + D")
    models = joint.model_set(joint.PAPER_MODELS, ["I + D:I", "D:I"])
    assert list(models) == ["D", "I", "D_I", "D_I_DxI", "I_DxI", "DxI"]


def test_calibration_pairs_checks_row_counts(tmp_path):
    p = write_sequence(tmp_path, "a")
    np.save(p["depth"], np.zeros((39, 16), np.float32))
    with pytest.raises(SynthlocError, match=r"depth\.npy: 39 descriptor rows"):
        joint.calibration_pairs([p["depth"]], [p["intensity"]], [p["overlap"]], ["a"])
    with pytest.raises(SynthlocError, match="at least one calibration"):
        joint.calibration_pairs([], [], [])


# -- bootstrap ---------------------------------------------------------------------------------------------------
def test_bootstrap_balanced_and_seeded():
    O = np.r_[np.full(30, 0.8), np.full(300, 0.05), np.full(20, 0.3)]
    idx = joint.bootstrap_indices(O, 6, 101, 0.3, seed=5)
    assert idx.shape == (6, 101)
    pos = (O[idx] >= 0.3).sum(axis=1)
    assert (pos == 50).all()  # half (floor) overlapping, the rest not
    np.testing.assert_array_equal(idx, joint.bootstrap_indices(O, 6, 101, 0.3, seed=5))
    assert not np.array_equal(idx, joint.bootstrap_indices(O, 6, 101, 0.3, seed=6))
    # sample b does not depend on how many samples are drawn (smoke 5 = the first 5 of 100)
    np.testing.assert_array_equal(idx[:3], joint.bootstrap_indices(O, 3, 101, 0.3, seed=5))
    # with replacement: 101 draws from 50 overlapping pairs must repeat some
    assert len(np.unique(idx[0, :50])) < 50
    with pytest.raises(SynthlocError, match="needs both"):
        joint.bootstrap_indices(np.full(10, 0.1), 2, 10, 0.3, 0)


# -- estimators --------------------------------------------------------------------------------------------------
def test_mm_recovers_planted_coefficients_under_outliers_ols_does_not():
    g = np.random.default_rng(3)
    n = 500
    D, I = g.uniform(0, 1.4, n), g.uniform(0, 1.4, n)
    f = joint.parse_formula("D + I + D:I")
    beta = np.array([0.95, -0.3, -0.4, 0.12])
    X = f.design(D, I)
    y = X @ beta + g.normal(0, 0.02, n)
    far = np.argsort(D + I)[-int(0.4 * n) :]  # 20 % gross outliers among the distant pairs: O reads ~1
    out = g.choice(far, int(0.2 * n), replace=False)
    y[out] = g.uniform(0.9, 1.0, len(out))
    mm, ols = robust.fit_mm(y, X), robust.fit_ols(y, X)
    assert np.abs(mm.params - beta).max() < 0.03, mm.params
    assert np.abs(ols.params - beta).max() > 0.15, ols.params
    assert mm.converged
    assert mm.adj_r2 > 0.9 > ols.adj_r2


def test_significance_summary():
    g = np.random.default_rng(0)
    rows = [
        ("m", "OLS", b, t, c, 0.1, p, 0.5, 0.5, 1, 100, True)
        for b in range(50)
        for t, c, p in (
            ("Intercept", 1 + g.normal(0, 0.01), 1e-9),
            ("D", g.normal(0, 0.05), 0.5),
            ("I", -0.4 + g.normal(0, 0.05), 1e-6),
        )
    ]
    fits = pd.DataFrame(
        rows,
        columns=["model", "estimator", "b", "term", "coef", "se", "pvalue", "r2", "adj_r2", "scale", "n", "converged"],
    )
    s = joint.summarise_coefficients(fits).set_index("term")
    assert bool(s.loc["I", "significant"]) and not bool(s.loc["D", "significant"])
    assert s.loc["I", "share_p_below_alpha"] == 1.0 and s.loc["D", "share_p_below_alpha"] == 0.0
    assert s.loc["I", "mean"] == pytest.approx(-0.4, abs=0.03)


def test_fit_and_summarise_jobs(tmp_path):
    seqs = [write_sequence(tmp_path, "cal", seed=1, n=50)]
    fits = []
    for text in ("I", "I + D:I", "D + I + D:I"):
        f = joint.parse_formula(text)
        out = tmp_path / "fits" / f"{f.slug}.csv"
        joint.fit_model_job(
            text,
            [s["depth"] for s in seqs],
            [s["intensity"] for s in seqs],
            [s["overlap"] for s in seqs],
            ["x/cal"],
            str(out),
            n_bootstrap=3,
            bootstrap_pairs=120,
            positive_overlap=0.3,
            **MM,
            seed=1,
        )
        fits.append(str(out))
    coefs, comp, models = tmp_path / "coefficients.csv", tmp_path / "model_comparison.csv", tmp_path / "m.json"
    joint_summary.summarise_job(
        fits,
        str(coefs),
        str(comp),
        str(models),
        eval_models=["D + I + D:I", "I + D:I"],
        intensity="intensity",
        alpha=0.05,
        ci=0.95,
        efficiency=0.95,
        breakdown_point=0.5,
        n_bootstrap=3,
        bootstrap_pairs=120,
        positive_overlap=0.3,
        seed=1,
        calibration=["x/cal"],
    )
    c = pd.read_csv(coefs)
    assert set(c["estimator"]) == {"OLS", "MM"} and (c["n_fits"] == 3).all()
    m = pd.read_csv(comp)
    assert m.loc[(m["model"] == "I + D:I") & (m["estimator"] == "MM"), "paper_adj_r2"].item() == 0.70
    assert m["model"].tolist()[:2] == ["I", "I"]  # the paper's order: D, I, I + D:I, then the others
    assert (m["adj_r2_mean"] > 0.5).all()  # intensity distances do explain the synthetic overlap
    doc = json.loads(models.read_text())
    assert doc["mm"]["efficiency"] == 0.95 and doc["mm"]["breakdown_point"] == 0.5
    assert doc["mm"]["c_mm"] == pytest.approx(4.685, abs=1e-3)
    entry = doc["models"]["I + D:I"]
    sub = c[(c["model"] == "I + D:I") & (c["estimator"] == "MM")].set_index("term")["mean"]
    assert entry["MM"]["D:I"] == pytest.approx(sub["D:I"])
    D, I = np.array([[0.1, 0.5]]), np.array([[0.2, 0.9]])
    pred = joint.predict(entry, "MM", D, I)
    expect = entry["MM"]["Intercept"] + entry["MM"]["I"] * I + entry["MM"]["D:I"] * D * I
    np.testing.assert_allclose(pred, expect)
    # rerunning a fit gives identical numbers (seeded bootstrap)
    again = tmp_path / "again.csv"
    joint.fit_model_job(
        "I",
        [seqs[0]["depth"]],
        [seqs[0]["intensity"]],
        [seqs[0]["overlap"]],
        ["x/cal"],
        str(again),
        n_bootstrap=3,
        bootstrap_pairs=120,
        positive_overlap=0.3,
        **MM,
        seed=1,
    )
    pd.testing.assert_frame_equal(pd.read_csv(again), pd.read_csv(fits[0]))


def test_per_sequence_job_matches_the_calibration_fit_and_names_unfittable_sequences(tmp_path):
    s = write_sequence(tmp_path, "seq", seed=2, n=50)
    out = tmp_path / "per_seq.csv"
    ps = per_sequence.per_sequence_job(
        "x/seq",
        "evaluation",
        str(s["depth"]),
        str(s["intensity"]),
        str(s["overlap"]),
        str(out),
        models=["D", "I", "I + D:I"],
        n_bootstrap=3,
        bootstrap_pairs=120,
        positive_overlap=0.3,
        **MM,
        seed=1,
    )
    assert set(ps["model"]) == {"D", "I", "I + D:I"} and set(ps["estimator"]) == {"OLS", "MM"}
    assert (ps["sequence"] == "x/seq").all() and (ps["n_fits"] == 3).all()
    O = np.load(s["overlap"])
    i, j = pairs.pair_index(len(O))
    assert ps["positive_rate"].iloc[0] == pytest.approx((O[i, j] >= 0.3).mean())
    # same seed, same samples: the numbers equal those of the calibration fit of that sequence
    fit = joint.fit_model_job(
        "I + D:I",
        [s["depth"]],
        [s["intensity"]],
        [s["overlap"]],
        ["x/seq"],
        str(tmp_path / "fit.csv"),
        n_bootstrap=3,
        bootstrap_pairs=120,
        positive_overlap=0.3,
        **MM,
        seed=1,
    )
    ref = joint.compare_models(fit).set_index("estimator")["adj_r2_mean"]
    got = ps[ps["model"] == "I + D:I"].set_index("estimator")["adj_r2_mean"]
    np.testing.assert_allclose(got[["OLS", "MM"]], ref[["OLS", "MM"]], rtol=1e-5)
    pd.testing.assert_frame_equal(pd.read_csv(out)[["model", "estimator"]], ps[["model", "estimator"]])
    # a sequence where every pair overlaps cannot be balanced: it is named with the reason, not dropped
    full = tmp_path / "full"
    full.mkdir()
    np.save(full / "overlap.npy", np.ones((20, 20), np.float32))
    for m in ("depth", "intensity"):
        np.save(full / f"{m}.npy", np.eye(20, 8, dtype=np.float32))
    bad = per_sequence.per_sequence_job(
        "x/full",
        "evaluation",
        str(full / "depth.npy"),
        str(full / "intensity.npy"),
        str(full / "overlap.npy"),
        str(tmp_path / "full.csv"),
        models=["D"],
        n_bootstrap=2,
        bootstrap_pairs=50,
        positive_overlap=0.3,
        **MM,
        seed=1,
    )
    assert (bad["n_fits"] == 0).all() and bad["note"].str.contains("balanced bootstrap needs both").all()
    assert (tmp_path / "full.csv").exists()


def test_the_block_bootstrap_draws_only_pairs_of_drawn_frames():
    """With frame blocks, a replicate's pairs come from frames the moving-block bootstrap drew, in proportion to
    m_i m_j; every sample stays balanced."""
    n = 40
    i, j = np.triu_indices(n, k=1)
    pairs = pd.DataFrame({"sequence": "s", "i": i, "j": j})
    O = np.where(np.abs(i - j) < 5, 0.9, 0.1)
    fb = joint.FrameBlocks(np.zeros(len(i), dtype=int), i, j, (n,), (5,))
    idx = joint.bootstrap_indices(O, 20, 200, 0.3, seed=3, frames=fb)
    assert (O[idx[:, :100]] >= 0.3).all() and (O[idx[:, 100:]] < 0.3).all()
    for b in range(20):
        g = np.random.default_rng(stable_seed(3, "joint", "bootstrap", b))
        w = fb.weights(g)
        assert (w[idx[b]] > 0).all()  # never a pair with an undrawn frame
    assert len(np.unique(idx)) < len(np.unique(joint.bootstrap_indices(O, 20, 200, 0.3, seed=3)))
    with pytest.raises(SynthlocError, match="frames.csv"):
        joint.frame_blocks(pairs, [], 1.0)


# -- pooled calibration, transfer, slopes --------------------------------------------------------------------------
BETA = np.array([0.95, -0.30, -0.35, 0.10])  # O = a + b D + c I + d D I


def planted_sequence(tmp_path, name, n, beta, seed):
    """A sequence of n frames whose overlap is planted: O = beta . (1, D, I, D I) + heavy-tailed noise (t, 2 df),
    D and I the distances of two different embeddings of the frames' angle on a loop; frames 0.1 s apart."""
    g = np.random.default_rng(seed)
    a = np.sort(g.uniform(0, 6 * np.pi, n))
    depth = np.column_stack([np.cos(a), np.sin(a), g.normal(0, 0.05, (n, 6))])
    inten = np.column_stack([np.cos(2 * a), np.sin(2 * a), 0.5 * np.cos(a), g.normal(0, 0.05, (n, 5))])
    D, I = pairs.distance_matrix(depth), pairs.distance_matrix(inten)
    noise = np.triu(0.02 * g.standard_t(2, (n, n)), 1)
    O = np.clip(beta[0] + beta[1] * D + beta[2] * I + beta[3] * D * I + noise + noise.T, 0, 1)
    folder = tmp_path / name
    folder.mkdir(parents=True)
    for k, v in (("depth", depth), ("intensity", inten), ("overlap", O)):
        np.save(folder / f"{k}.npy", v.astype(np.float32 if k != "overlap" else np.float64))
    pd.DataFrame({"index": range(n), "timestamp": np.arange(n) * 0.1}).to_csv(folder / "frames.csv", index=False)
    return {
        k: str(folder / f"{k}.{'csv' if k == 'frames' else 'npy'}") for k in ("depth", "intensity", "overlap", "frames")
    }


def pooled_fit(tmp_path, seqs, names, tag, n_bootstrap=6):
    out = tmp_path / f"{tag}.csv"
    fits = joint.fit_model_job(
        "D + I + D:I",
        [s["depth"] for s in seqs],
        [s["intensity"] for s in seqs],
        [s["overlap"] for s in seqs],
        names,
        str(out),
        n_bootstrap=n_bootstrap,
        bootstrap_pairs=1500,
        positive_overlap=0.3,
        **MM,
        seed=4,
        frames=[s["frames"] for s in seqs],
        block_s=0.5,
    )
    return joint.summarise_coefficients(fits).set_index(["estimator", "term"])["mean"]


def test_pooled_calibration_recovers_planted_coefficients_and_a_differing_sequence_pulls_it(tmp_path):
    a = planted_sequence(tmp_path, "x/a", 60, BETA, 1)
    b = planted_sequence(tmp_path, "x/b", 90, BETA, 2)
    pooled = pooled_fit(tmp_path, [a, b], ["x/a", "x/b"], "same")
    terms = ["Intercept", "D", "I", "D:I"]
    np.testing.assert_allclose(pooled.loc["MM"].loc[terms], BETA, atol=0.03)
    # the second (larger) sequence with another depth slope: alone it gives its own, pooled lies in between
    other = BETA + np.array([0.0, 0.15, 0.0, 0.0])
    b2 = planted_sequence(tmp_path, "x/b2", 90, other, 2)
    alone_a = pooled_fit(tmp_path, [a], ["x/a"], "a")
    alone_b = pooled_fit(tmp_path, [b2], ["x/b2"], "b2")
    mixed = pooled_fit(tmp_path, [a, b2], ["x/a", "x/b2"], "mixed")
    for est in ("OLS", "MM"):
        assert alone_a.loc[(est, "D")] == pytest.approx(BETA[1], abs=0.04), est
        assert alone_b.loc[(est, "D")] == pytest.approx(other[1], abs=0.04), est
        lo, hi = alone_a.loc[(est, "D")], alone_b.loc[(est, "D")]
        assert lo + 0.02 < mixed.loc[(est, "D")] < hi - 0.02, (est, lo, mixed.loc[(est, "D")], hi)


def test_blocks_never_span_calibration_sequences():
    """Each sequence's frames are block-resampled on their own: a pair's weight is the product of its own
    sequence's multiplicities, and a sequence whose frames were not drawn gets no pair."""
    i, j = np.triu_indices(30, 2)
    seq = np.r_[np.zeros(len(i), int), np.ones(len(i), int)]
    fb = joint.FrameBlocks(seq, np.r_[i, i], np.r_[j, j], (30, 30), (5, 5))
    for b in range(5):
        g = np.random.default_rng(b)
        w = fb.weights(g)
        g = np.random.default_rng(b)
        from synthloc.blockboot import block_multiplicities

        m0 = block_multiplicities(30, 5, 1, g)[0]
        m1 = block_multiplicities(30, 5, 1, g)[0]
        np.testing.assert_array_equal(w, np.r_[m0[i] * m0[j], m1[i] * m1[j]])


def test_out_of_sample_r2_is_the_in_sample_one_on_the_calibration_sequence(tmp_path):
    from synthloc.joint import per_sequence

    cal = planted_sequence(tmp_path, "x/cal", 50, BETA, 3)
    ev = planted_sequence(tmp_path, "x/ev", 40, BETA + np.array([0.0, 0.1, -0.1, 0.0]), 4)
    kw = dict(n_bootstrap=4, bootstrap_pairs=400, positive_overlap=0.3, seed=2, block_s=0.5, **MM)
    fits = []
    for text in ("I", "D + I + D:I"):
        out = tmp_path / f"{joint.parse_formula(text).slug}.csv"
        files = [[cal[k]] for k in ("depth", "intensity", "overlap")]
        joint.fit_model_job(text, *files, ["x/cal"], str(out), frames=[cal["frames"]], **kw)
        fits.append(str(out))
    jd = tmp_path / "joint"
    names = [str(jd / f) for f in ("coefficients.csv", "model_comparison.csv", "models.json")]
    joint_summary.summarise_job(
        fits,
        *names,
        eval_models=["D + I + D:I"],
        intensity="intensity",
        alpha=0.05,
        ci=0.95,
        efficiency=0.95,
        breakdown_point=0.5,
        calibration=["x/cal"],
        pair_files=([cal["depth"]], [cal["intensity"]], [cal["overlap"]]),
        frames=[cal["frames"]],
        slopes_csv=str(jd / "slopes.csv"),
        **{k: kw[k] for k in ("n_bootstrap", "bootstrap_pairs", "positive_overlap", "seed", "block_s")},
    )
    comp = pd.read_csv(names[1]).set_index(["model", "estimator"])
    per = {}
    for key, s in (("x/cal", cal), ("x/ev", ev)):
        per[key] = per_sequence.per_sequence_job(
            key,
            "calibration" if key == "x/cal" else "evaluation",
            s["depth"],
            s["intensity"],
            s["overlap"],
            str(tmp_path / f"{key.replace('/', '_')}.csv"),
            models=["I", "D + I + D:I"],
            frames=s["frames"],
            coefficients=names[0],
            **kw,
        ).set_index(["model", "estimator"])
    for col in ("cal_r2_w", "cal_r2_plain"):
        np.testing.assert_allclose(per["x/cal"][col], comp.loc[per["x/cal"].index, col], rtol=5e-6)  # %.6g
    # OLS maximises the plain R^2 on each sample: out of sample, the calibrated OLS coefficients do worse
    ols = per["x/ev"].xs("OLS", level="estimator")
    assert (ols["cal_r2_plain"] < ols["plain_r2_mean"]).all()
    assert (per["x/ev"]["cal_r2_w"] > 0.5).all()  # the same kind of room: the calibration transfers
    slopes = pd.read_csv(jd / "slopes.csv")
    assert set(slopes["distance"]) == {"D", "I"} and (slopes["share_rising"] < 0.05).all()  # all planted < 0
    # the report's calibration paragraphs: in-sample table, slopes, and the transfer table per sequence
    from synthloc.report import calibration as rc
    from synthloc.report.common import Doc

    doc = Doc(tmp_path / "report.md")
    meta = json.loads(Path(names[2]).read_text())
    assert meta["calibration"] == ["x/cal"] and meta["slopes"] and meta["monotone"]["mode"] == "off"
    rc.slopes_and_monotone(doc, meta, pd.read_csv(names[1]))
    rc.transfer_table(doc, pd.concat([p.reset_index() for p in per.values()]), ["D + I + D:I"])
    text = "\n".join(doc.lines)
    assert "R^2_w (mean coef.)" in text and "share of pairs rising" in text and "D + I + D:I MM R^2_w" in text
    r = per["x/ev"].loc[("D + I + D:I", "MM")]
    assert f"| x/ev | evaluation | {r['r2_mean']:.2f} / {r['cal_r2_w']:.2f} |" in text


def test_slopes_and_the_monotone_choice():
    from synthloc.joint import per_sequence

    D, I = np.array([0.2, 0.5, 1.0, 1.5]), np.array([0.1, 0.9, 1.2, 2.0])
    s = per_sequence.slopes(("D", "I", "D:I"), np.array([1.0, -0.5, -0.2, 0.4]), D, I)
    np.testing.assert_allclose(s["D"], -0.5 + 0.4 * I)  # rises where I > 1.25: one pair of four
    np.testing.assert_allclose(s["I"], -0.2 + 0.4 * D)  # rises where D > 0.5: two pairs
    assert set(per_sequence.slopes(("I",), np.array([1.0, -0.3]), D, I)) == {"I"}
    rows = []
    for model, est, coef in (
        ("D + I + D:I", "MM", [1.0, -0.5, -0.2, 0.4]),
        ("D + I", "MM", [1.0, -0.3, -0.1]),
        ("D + I + D:I", "OLS", [1.0, -0.5, -0.2, 0.0]),
        ("D + I", "OLS", [1.0, 0.1, -0.1]),
        ("I + D:I", "MM", [1.0, 0.2, -0.1]),
        ("I", "MM", [1.0, 0.3]),
        ("D", "MM", [1.0, -0.2]),
        ("I", "OLS", [1.0, -0.4]),
        ("I + D:I", "OLS", [1.0, -0.4, 0.0]),
        ("D", "OLS", [1.0, 0.2]),
    ):
        f = joint.parse_formula(model)
        rows += [{"model": f.text, "estimator": est, "term": t, "mean": c} for t, c in zip(f.names, coef)]
    coefs = pd.DataFrame(rows)
    tab = per_sequence.slope_table(coefs, [joint.parse_formula("D + I + D:I")], D, I).set_index(
        ["estimator", "distance"]
    )
    assert tab.loc[("MM", "D"), "share_rising"] == 0.25 and tab.loc[("MM", "I"), "share_rising"] == 0.5
    formulas = joint.model_set(joint.PAPER_MODELS, [])
    ch = per_sequence.monotone_choice(coefs, formulas, ["D + I + D:I", "I + D:I"], D, I, 0.0)
    assert ch["D + I + D:I"]["MM"]["dropped"] == ["D:I"]  # D + I is monotone
    assert ch["D + I + D:I"]["OLS"]["dropped"] == []  # no interaction: already monotone
    # I + D:I rises and so does I alone: nothing monotone is left, the model is kept and says so
    assert ch["I + D:I"]["MM"]["dropped"] == [] and "note" in ch["I + D:I"]["MM"]
    assert ch["I + D:I"]["OLS"]["dropped"] == []
    # the tolerance: a quarter of the pairs rising with D is allowed, half rising with I is not
    assert (
        per_sequence.monotone_choice(coefs, formulas, ["D + I + D:I"], D, I, 0.5)["D + I + D:I"]["MM"]["dropped"] == []
    )
    models = {"D + I + D:I": {"slug": "D_I_DxI", "terms": ["Intercept", "D", "I", "D:I"], "MM": {}, "OLS": {}}}
    models = per_sequence.apply_monotone(models, coefs, ch)
    assert models["D + I + D:I"]["MM"] == {"Intercept": 1.0, "D": -0.3, "I": -0.1, "D:I": 0.0}
    pred = joint.predict(models["D + I + D:I"], "MM", D, I)
    np.testing.assert_allclose(pred, 1.0 - 0.3 * D - 0.1 * I)
    # D + I whose D slope is positive falls back to I alone
    ch = per_sequence.monotone_choice(coefs, formulas, ["D + I"], D, I, 0.0)
    assert ch["D + I"]["OLS"]["terms"] == ["I"] and ch["D + I"]["OLS"]["dropped"] == ["D"]
    # the nested models must be fitted: a one-line config error names joint.models
    with pytest.raises(SynthlocError, match=r"joint.models: .*O ~ D \+ I \(nested"):
        per_sequence.check_monotone(
            {"monotone": "drop_terms", "eval_models": ["D + I + D:I"]}, joint.model_set(["D + I + D:I", "I"], [])
        )
    per_sequence.check_monotone({"monotone": "drop_terms", "eval_models": ["D + I + D:I"]}, formulas)


def test_a_calibration_list_naming_an_unknown_sequence_is_a_config_error():
    import yaml

    from synthloc import config
    from synthloc.plan import Plan

    root = Path(__file__).resolve().parents[1]
    c = config.validate(yaml.safe_load((root / "config" / "smoke.yaml").read_text()))
    c["roles"]["calibration"] = [*c["roles"]["calibration"], "smoke_room/t09"]
    with pytest.raises(SynthlocError) as e:
        Plan(c, root)
    msg = str(e.value)
    assert "\n" not in msg and "roles.calibration" in msg and "smoke_room/t09" in msg
    # several calibration sequences are fine: every one is a calibration sequence of the plan
    c["roles"]["calibration"] = ["smoke_room/t02", "smoke_room/t03"]
    c["roles"]["evaluation"] = [t for t in c["roles"]["evaluation"] if t not in c["roles"]["calibration"]]
    plan = Plan(c, root)
    assert [k.id for k in plan.calibration()] == ["smoke_room/t02", "smoke_room/t03"]
    assert plan.eval_role("smoke_room/t03") == "calibration"
