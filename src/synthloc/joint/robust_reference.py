"""The MM fit as it was before it was vectorised: statsmodels' deterministic starts and RLM M-step, one sample
at a time (about 0.5 s a fit of 2,000 pairs). Kept as the reference that `robust.fit_mm_batch` is checked against
(tests/test_robust.py: same coefficients, scale and R^2 on the same samples) and that bench/bench_joint.py times;
the pipeline does not use it.
"""

from __future__ import annotations

import warnings

import numpy as np

from .robust import Fit, MMSettings, _tukey_rho, _tukey_weights, lmrob_correction, robust_r2


def reference_fit_ols(y: np.ndarray, X: np.ndarray) -> Fit:
    """Ordinary least squares by statsmodels, with the usual R^2 and adjusted R^2."""
    import statsmodels.api as sm

    r = sm.OLS(y, X).fit()
    return Fit(
        np.asarray(r.params),
        np.asarray(r.bse),
        np.asarray(r.pvalues),
        float(r.rsquared),
        float(r.rsquared_adj),
        float(np.sqrt(r.scale)),
        True,
    )


def _ref_mscale(r: np.ndarray, c: float, b: float, n_params: int, s0: float | None = None) -> float:
    """The M-scale s solving sum rho(r/s) / (n - p) = b (robustbase's normalisation), by its fixed-point iteration."""
    a = np.abs(r)
    s = float(s0) if s0 else float(np.median(a)) / 0.6745
    if not s > 0:
        s = float(a.mean())
    if not s > 0:
        return 0.0
    denom = (len(r) - n_params) * b
    for _ in range(200):
        s_new = s * np.sqrt(_tukey_rho(a / s, c).sum() / denom)
        if abs(s_new / s - 1) < 1e-10:
            return float(s_new)
        s = s_new
    return float(s)


def _ref_s_steps(
    y: np.ndarray, X: np.ndarray, beta: np.ndarray, c: float, b: float, steps: int, tol: float = 1e-7
) -> tuple[float, np.ndarray]:
    """Up to `steps` IRWLS steps of the S-estimator from `beta` (scale re-solved each step); (scale, beta)."""
    p = X.shape[1]
    s = None
    for _ in range(steps):
        r = y - X @ beta
        s = _ref_mscale(r, c, b, p, s)
        if s <= 0:
            return 0.0, beta
        sw = np.sqrt(_tukey_weights(r / s, c))
        new = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)[0]
        done = np.abs(new - beta).max() <= tol * max(1.0, np.abs(beta).max())
        beta = new
        if done:
            break
    return _ref_mscale(y - X @ beta, c, b, p, s), beta


def reference_s_estimate(
    y: np.ndarray, X: np.ndarray, breakdown_point: float = 0.5, keep: int = 2
) -> tuple[np.ndarray, float]:
    """S-estimate of regression (Tukey bisquare, given breakdown point) from statsmodels' deterministic starts.

    Every DetS start (Hubert et al. 2012, as `RLMDetS` builds them) takes two IRWLS steps; the `keep` with the
    smallest scale are refined to convergence, as robustbase's fast-S refines its best candidates. The scale
    equation is robustbase's, sum rho(r/s) / (n - p) = b, so the result matches R's lmrob S-step (statsmodels
    divides by n and stops its refinement early: on small samples its S-solution is visibly worse).
    """
    from statsmodels.robust.resistant_linear_model import RLMDetS

    n, p = X.shape
    dets = RLMDetS(y, X, breakdown_point=breakdown_point)
    c, b = float(dets.norm.c), float(dets.mscale.scale_bias)
    try:
        starts = [np.asarray(s, dtype=np.float64) for s in dets._get_start_params(max(n // 2 + 1, p + 1))]
    except AttributeError:  # a statsmodels without the (private) start generator: its own best S-fit
        starts = [np.asarray(dets.fit(max(n // 2 + 1, p + 1)).params)]
    cands = sorted((_ref_s_steps(y, X, s, c, b, 2) for s in starts), key=lambda t: t[0])
    refined = [_ref_s_steps(y, X, beta, c, b, 200) for _, beta in cands[:keep]]
    scale, beta = min(refined, key=lambda t: t[0])
    return beta, scale


def reference_fit_mm(y: np.ndarray, X: np.ndarray, settings: MMSettings = MMSettings()) -> Fit:
    """MM-estimate: `s_estimate`, then statsmodels' RLMDetSMM M-step (95 % efficient bisquare) at the fixed S-scale.

    Its R^2 is the robust R^2_w of R's summary.lmrob (`robust_r2`).
    """
    from statsmodels.robust.resistant_linear_model import RLMDetSMM

    y = np.asarray(y, dtype=np.float64)
    beta_s, scale = reference_s_estimate(y, X, settings.breakdown_point)
    if not scale > 0:
        raise ValueError("S-scale is zero (more than half the observations fitted exactly)")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = RLMDetSMM(y, X, efficiency=settings.efficiency, breakdown_point=settings.breakdown_point)
        r = model.fit(scale_binding=True, start=(beta_s, scale))
    # RLMDetSMM's M-step runs statsmodels' RLM IRLS with its default limit of 50 iterations
    converged = int(r.fit_history["iteration"]) < 50 and not any("converge" in str(w.message).lower() for w in caught)
    params = np.asarray(r.params)
    fitted = X @ params
    norm = model.norm_mean
    weights = norm.weights((y - fitted) / scale)
    r2, adj = robust_r2(y, fitted, weights, lmrob_correction(float(norm.c)), X.shape[1])
    return Fit(params, np.asarray(r.bse), np.asarray(r.pvalues), r2, adj, scale, converged)
