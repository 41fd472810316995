"""The estimators against R: robustbase's lmrob MM fit of the stackloss data, and the robust R^2_w."""

from __future__ import annotations

import numpy as np
import pytest

from synthloc import robust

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
