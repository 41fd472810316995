"""The estimators against R: robustbase's lmrob MM fit of the stackloss data and of committed samples of
calibration pairs, the robust R^2_w, and the vectorised fit against the per-sample implementation it replaced."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from synthloc import joint
from synthloc.joint import robust, robust_starts

# R 4.3 / robustbase: summary(lmrob(stack.loss ~ ., data = stackloss)) (tests/lmrob-data.Rout.save of robustbase)
R_STACKLOSS = {"coef": [-41.52462, 0.93885, 0.57955, -0.11292], "scale": 1.912, "r2": 0.9593, "adj_r2": 0.9521}


def stackloss():
    import statsmodels.datasets.stackloss as sl

    d = sl.load_pandas().data
    X = np.column_stack([np.ones(len(d)), d[["AIRFLOW", "WATERTEMP", "ACIDCONC"]].to_numpy()])
    return d["STACKLOSS"].to_numpy(dtype=float), X


def test_mm_matches_r_lmrob_on_stackloss():
    y, X = stackloss()
    f = robust.fit_mm(y, X)
    np.testing.assert_allclose(f.params, R_STACKLOSS["coef"], rtol=2e-4, atol=2e-5)
    assert f.scale == pytest.approx(R_STACKLOSS["scale"], abs=6e-4)
    assert f.r2 == pytest.approx(R_STACKLOSS["r2"], abs=6e-5)
    assert f.adj_r2 == pytest.approx(R_STACKLOSS["adj_r2"], abs=6e-5)


def test_robust_r2_known_cases():
    # robustbase's hard-coded correction for the default bisquare
    assert robust.lmrob_correction(4.685061) == pytest.approx(1.207617, abs=1e-6)
    # R's published MM fit of stackloss plugged in: R's reported R^2 and adjusted R^2
    import statsmodels.robust.norms as rn

    y, X = stackloss()
    fitted = X @ np.array(R_STACKLOSS["coef"])
    w = rn.TukeyBiweight(c=4.685061).weights((y - fitted) / R_STACKLOSS["scale"])
    r2, adj = robust.robust_r2(y, fitted, w, robust.lmrob_correction(4.685061), 4)
    assert r2 == pytest.approx(0.9593, abs=6e-5) and adj == pytest.approx(0.9521, abs=6e-5)
    # unit weights, correction 1: the classical R^2 of an OLS fit
    ols = robust.fit_ols(y, X)
    r2, adj = robust.robust_r2(y, X @ ols.params, np.ones_like(y), 1.0, 4)
    assert r2 == pytest.approx(ols.r2, rel=1e-12) and adj == pytest.approx(ols.adj_r2, rel=1e-12)
    # hand-computed: y = [0, 1, 2, 3], fitted = [0, 1, 2, 2], w = [1, 1, 1, .5], a = 2
    # ybar_w = 4.5/3.5, yMy = 6.2143, rMr = 0.5 -> R^2 = 5.7143/6.7143
    r2, adj = robust.robust_r2(np.array([0.0, 1, 2, 3]), np.array([0.0, 1, 2, 2]), np.array([1, 1, 1, 0.5]), 2.0, 2)
    ybar = 4.5 / 3.5
    yMy = ybar**2 + (1 - ybar) ** 2 + (2 - ybar) ** 2 + 0.5 * (3 - ybar) ** 2
    assert r2 == pytest.approx((yMy - 0.5) / (yMy + 0.5))
    assert adj == pytest.approx(1 - (1 - r2) * 3 / 2)


# -- against R's lmrob on committed samples of calibration pairs ---------------------------------------------------
# R 4.2.2 / robustbase 0.95.0, lmrob defaults, run from the repository root on the expanded samples:
#   library(robustbase)
#   d <- read.csv("tests/data/joint_calibration_sample.csv", comment.char = "#")
#   d <- d[rep(seq_len(nrow(d)), d$count), ]
#   fit <- lmrob(O ~ D + I + D:I, data = d); s <- summary(fit)
#   coef(fit); fit$scale; s$r.squared; s$adj.r.squared      (likewise the other models and the second file)
# (set.seed(7) before lmrob changes these by at most 1e-6.)
R_LMROB = {
    "joint_calibration_sample.csv": {
        "D + I + D:I": ([1.824161, -5.223991, -2.005833, 7.305028], 0.176618, 0.644747, 0.644213),
        "I + D:I": ([0.812683, -0.045702, -4.302569], 0.200490, 0.477007, 0.476483),
        "D + I": ([1.221823, -3.254321, 0.374227], 0.179081, 0.623799, 0.623422),
        "D": ([1.237662, -2.914201], 0.181917, 0.616080, 0.615888),
        "I": ([1.115340, -2.376526], 0.259176, 0.418784, 0.418493),
    },
    # 2,000 pairs of a short sequence (58 frames): only 336 distinct pairs, so the smallest starting subsets are
    # degenerate; the statsmodels implementation failed here ("Singular matrix") for the models with two regressors
    "joint_duplicated_sample.csv": {
        "D + I + D:I": ([0.316873, -0.353785, 0.039202, 0.643548], 0.081533, 0.025087, 0.023622),
        "I + D:I": ([0.238963, 0.244613, -0.286681], 0.082415, 0.021729, 0.020749),
        "D + I": ([0.263377, -0.110798, 0.181466], 0.082245, 0.022729, 0.021750),
        "D": ([0.319179, -0.075217], 0.082969, 0.003290, 0.002791),
        "I": ([0.244342, 0.159878], 0.082930, 0.014127, 0.013634),
    },
}
DATA = Path(__file__).parent / "data"


def committed_sample(name: str) -> pd.DataFrame:
    d = pd.read_csv(DATA / name, comment="#")
    return d.loc[d.index.repeat(d["count"])].reset_index(drop=True)


def design(d: pd.DataFrame, text: str) -> tuple[np.ndarray, np.ndarray]:
    return d["O"].to_numpy(), joint.parse_formula(text).design(d["D"].to_numpy(), d["I"].to_numpy())


@pytest.mark.parametrize("name", sorted(R_LMROB))
def test_mm_matches_r_lmrob_on_committed_calibration_samples(name):
    d = committed_sample(name)
    assert len(d) == 2000
    models = list(R_LMROB[name])
    ys, Xs = zip(*(design(d, t) for t in models))
    for text, y, X in zip(models, ys, Xs):
        coef, scale, r2, adj = R_LMROB[name][text]
        f = robust.fit_mm(y, X)
        np.testing.assert_allclose(f.params, coef, atol=5e-5, err_msg=text)
        assert f.scale == pytest.approx(scale, abs=5e-6), text
        assert (f.r2, f.adj_r2) == (pytest.approx(r2, abs=5e-6), pytest.approx(adj, abs=5e-6)), text
        assert f.converged


def test_start_subsets_are_statsmodels_ones():
    """The vectorised starting subsets equal statsmodels' `_get_detcov_startidx` (as sets), start by start."""
    from statsmodels.robust.covariance import _get_detcov_startidx

    d = committed_sample("joint_calibration_sample.csv")
    g = np.random.default_rng(0)
    for text in ("D + I + D:I", "I"):
        X = design(d, text)[1]
        Z = np.stack([X[:, 1:], X[g.permutation(len(X))][:, 1:]])  # two samples in one call
        idx, ok = robust_starts.start_subsets(Z, 1001)
        assert idx.shape == (2, 22 if text != "I" else 2, 1001) and ok.all()
        for b in range(2):
            ref = _get_detcov_startidx(Z[b], 1001, None, "all")
            assert [set(s) for s in idx[b]] == [set(r[0]) for r in ref], text
    # the duplicated sample: the 0.4 % truncation set is degenerate, its four starts are dropped, the rest kept
    X = design(committed_sample("joint_duplicated_sample.csv"), "D + I")[1]
    _, ok = robust_starts.start_subsets(X[None, :, 1:], 1001)
    assert not ok[0, :4].any() and ok[0, 4:].all()
    # a row at the coordinate-wise median: its spatial sign is 0 (statsmodels divides 0 by 0), the start usable
    Z = g.normal(size=(201, 2))
    Z[0] = (np.sort(Z[1:], axis=0)[99] + np.sort(Z[1:], axis=0)[100]) / 2
    with np.errstate(all="raise"):
        idx, ok = robust_starts.start_subsets(Z[None], 101)
    assert ok.all() and idx.shape == (1, 22, 101)


def test_batched_mm_equals_the_per_sample_reference():
    """Same samples, same coefficients: fit_mm_batch against the statsmodels-based implementation it replaced."""
    from synthloc.joint.robust_reference import reference_fit_mm, reference_fit_ols

    d = committed_sample("joint_calibration_sample.csv")
    y, X = design(d, "I + D:I")
    g = np.random.default_rng(1)
    idx = np.stack([np.arange(len(y)), g.integers(0, len(y), len(y)), g.integers(0, len(y), len(y))])
    fb, ob = robust.fit_mm_batch(y[idx], X[idx]), robust.fit_ols_batch(y[idx], X[idx])
    for b, rows in enumerate(idx):
        ref = reference_fit_mm(y[rows], X[rows])
        np.testing.assert_allclose(fb.params[b], ref.params, atol=1e-6)
        np.testing.assert_allclose(fb.bse[b], ref.bse, rtol=1e-5)
        assert fb.scale[b] == pytest.approx(ref.scale, rel=1e-9) and fb.r2[b] == pytest.approx(ref.r2, abs=1e-7)
        assert bool(fb.converged[b]) == ref.converged
        ols = reference_fit_ols(y[rows], X[rows])
        np.testing.assert_allclose(ob.params[b], ols.params, rtol=1e-9)
        np.testing.assert_allclose(ob.pvalues[b], ols.pvalues, rtol=1e-6, atol=1e-300)
        assert ob.adj_r2[b] == pytest.approx(ols.adj_r2, rel=1e-12)


def test_mscale_solves_the_scale_equation():
    g = np.random.default_rng(2)
    r = np.stack([g.standard_t(3, 500), g.normal(0, 0.1, 500), np.r_[np.zeros(499), 1.0]])
    c, b = 1.547645, 0.1996
    s = robust.mscale(r, c, b, 4)
    lhs = robust._tukey_rho(r / s[:, None], c).sum(1) / (500 - 4)
    np.testing.assert_allclose(lhs[:2], b, rtol=1e-10)
    assert s[0] > s[1] > 0  # heavier tails, larger scale
    assert s[2] < 1e-20  # one non-zero residual: no positive root (sum rho < b (n - p) for every s)
    assert robust.mscale(np.zeros((1, 10)), c, b, 2)[0] == 0.0
    # the same root as the fixed-point iteration it replaced
    from synthloc.joint.robust_reference import _ref_mscale

    assert s[0] == pytest.approx(_ref_mscale(r[0], c, b, 4), rel=1e-9)


def test_tuning_table_is_statsmodels_own():
    """The default settings' bisquare constants are kept in robust.py (no statsmodels import a fit job); they
    must be exactly what statsmodels computes, and other settings still come from statsmodels."""
    import statsmodels.robust.norms as rnorms

    t = rnorms.TukeyBiweight()
    for bp, (c, b) in robust.S_TUNING.items():
        c_sm, _, b_sm = t.get_tuning(bp=bp)
        assert (c, b) == (float(c_sm), float(b_sm))
    for eff, c in robust.MM_TUNING.items():
        assert c == float(t.get_tuning(eff=eff)[0])
    robust._tuning.cache_clear()
    other = robust._tuning(0.25, 0.85)
    assert other == (float(t.get_tuning(bp=0.25)[0]), float(t.get_tuning(bp=0.25)[2]), float(t.get_tuning(eff=0.85)[0]))
