"""The joint model: formulas, calibration pairs, balanced seeded bootstrap, OLS vs MM under outliers, the jobs.

The pair helpers are tested in test_pairs.py, the estimators against R's lmrob in test_robust.py."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from synthloc import joint, pairs, robust
from synthloc.utils import SynthlocError, stable_seed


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
            seed=1,
        )
        fits.append(str(out))
    coefs, comp, models = tmp_path / "coefficients.csv", tmp_path / "model_comparison.csv", tmp_path / "m.json"
    joint.summarise_job(
        fits,
        str(coefs),
        str(comp),
        str(models),
        eval_models=["D + I + D:I", "I + D:I"],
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
        seed=1,
    )
    pd.testing.assert_frame_equal(pd.read_csv(again), pd.read_csv(fits[0]))


def test_per_sequence_job_matches_the_calibration_fit_and_names_unfittable_sequences(tmp_path):
    s = write_sequence(tmp_path, "seq", seed=2, n=50)
    out = tmp_path / "per_seq.csv"
    ps = joint.per_sequence_job(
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
    bad = joint.per_sequence_job(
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
