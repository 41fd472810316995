"""Regression estimators for the joint model: OLS, and the robust MM-estimator with its robust R^2_w.

Pure statistics on a response vector y and a design matrix X (numpy, scipy, statsmodels): nothing here knows
about overlap, descriptors or the paper's formulas; `joint` builds the designs and calls `fit_ols` / `fit_mm`,
which return the same `Fit`. Kept apart from the model so that the estimator can be checked on its own.

MM-estimator: it reproduces the defaults of R's `robustbase::lmrob` (the classic MM-estimator of Yohai 1987,
`setting` not "KS2014"): an S-estimate of 50 % breakdown with Tukey's bisquare, started from statsmodels'
deterministic starting sets (Hubert et al. 2012; R draws random subsamples instead) and refined with
robustbase's scale equation sum rho(r/s) / (n - p) = b (`s_estimate`); then statsmodels' `RLMDetSMM` M-step with
the S-scale held fixed and the bisquare tuned to 95 % Gaussian efficiency (`fit_mm`). Its R^2 is the robust
R^2_w of Renaud and Victoria-Feser (2010) with the correction R's `summary.lmrob` applies (`robust_r2`,
`lmrob_correction`).

How it was checked (tests/test_robust.py): on the stackloss data, `fit_mm` gives R's
`summary(lmrob(stack.loss ~ ., data = stackloss))` (robustbase's tests/lmrob-data.Rout.save) to four digits:
coefficients, scale 1.912, R^2 0.9593 and adjusted R^2 0.9521; `lmrob_correction` gives the 1.207617 that
robustbase hard-codes, and `robust_r2` with R's published fit plugged in gives R's R^2 values.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import cache

import numpy as np


# -- result, OLS --------------------------------------------------------------------------------------------------
@dataclass
class Fit:
    """One fitted model: coefficients, their standard errors and p-values, R^2 and adjusted R^2."""

    params: np.ndarray
    bse: np.ndarray
    pvalues: np.ndarray
    r2: float
    adj_r2: float
    scale: float
    converged: bool


def fit_ols(y: np.ndarray, X: np.ndarray) -> Fit:
    """Ordinary least squares (statsmodels), with the usual R^2 and adjusted R^2."""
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


# -- robust R^2_w -------------------------------------------------------------------------------------------------
@cache
def lmrob_correction(c: float) -> float:
    """E[w(r)] / E[psi'(r)] for Tukey's bisquare with tuning c, r ~ N(0, 1): the factor of R's summary.lmrob.

    w(r) = psi(r) / r = (1 - (r/c)^2)^2 on |r| <= c. For the default c = 4.685 (95 % efficiency) this is the
    1.207617 that robustbase hard-codes.
    """
    from scipy import integrate, stats

    def w(x):
        return (1 - (x / c) ** 2) ** 2

    def dpsi(x):
        u = (x / c) ** 2
        return (1 - u) * (1 - 5 * u)

    ew = integrate.quad(lambda x: w(x) * stats.norm.pdf(x), -c, c, epsabs=1e-12, epsrel=1e-12)[0]
    ed = integrate.quad(lambda x: dpsi(x) * stats.norm.pdf(x), -c, c, epsabs=1e-12, epsrel=1e-12)[0]
    return ew / ed


def robust_r2(
    y: np.ndarray, fitted: np.ndarray, weights: np.ndarray, correction: float, n_params: int, intercept: bool = True
) -> tuple[float, float]:
    """Robust R^2_w of Renaud and Victoria-Feser (2010) and its adjusted form, as R's summary.lmrob computes them.

    With robustness weights w_i = psi(r_i/s)/(r_i/s), weighted mean ybar_w = sum w y / sum w,
    yMy = sum w (y - ybar_w)^2 and rMr = sum w r^2:  R^2 = (yMy - rMr) / (yMy + rMr (a - 1)), a = `correction`;
    adjusted: 1 - (1 - R^2) (n - 1) / (n - p) (n - 0 without an intercept).
    """
    y = np.asarray(y, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    resid = y - np.asarray(fitted, dtype=np.float64)
    ybar = (w * y).sum() / w.sum() if intercept else 0.0
    yMy = (w * (y - ybar) ** 2).sum()
    rMr = (w * resid**2).sum()
    r2 = (yMy - rMr) / (yMy + rMr * (correction - 1))
    n = len(y)
    adj = 1 - (1 - r2) * ((n - int(intercept)) / (n - n_params))
    return float(r2), float(adj)


# -- MM-estimator -------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MMSettings:
    """The MM-estimator's settings, written into the outputs."""

    efficiency: float = 0.95
    breakdown_point: float = 0.5

    def describe(self) -> dict:
        import statsmodels
        import statsmodels.robust.norms as rnorms

        t = rnorms.TukeyBiweight()
        c_mm = float(t.get_tuning(eff=self.efficiency)[0])
        c_s = float(t.get_tuning(bp=self.breakdown_point)[0])
        return {
            "estimator": "MM: S-estimate, then statsmodels RLMDetSMM M-step with the S-scale fixed",
            "norm": "Tukey bisquare",
            "s_start": "S-estimator from statsmodels' deterministic starts (Hubert et al. 2012), best 2 refined "
            "to convergence; scale equation sum rho(r/s)/(n-p) = b as robustbase",
            "breakdown_point": self.breakdown_point,
            "c_s": round(c_s, 6),
            "efficiency": self.efficiency,
            "c_mm": round(c_mm, 6),
            "robust_r2": "R^2_w of Renaud & Victoria-Feser (2010) as summary.lmrob; adjusted by (n-1)/(n-p)",
            "r2_correction": round(lmrob_correction(c_mm), 6),
            "pvalues": "normal approximation on statsmodels' RLM H1 covariance",
            "statsmodels": statsmodels.__version__,
        }

    def short(self) -> str:
        d = self.describe()
        return (
            f"MM: Tukey bisquare, deterministic S start (breakdown {d['breakdown_point']}, c={d['c_s']:.4g}), "
            f"{d['efficiency']:.0%} efficiency (c={d['c_mm']:.4g}), S-scale fixed"
        )


def _tukey_rho(z: np.ndarray, c: float) -> np.ndarray:
    """Tukey's bisquare rho in statsmodels' scaling: c^2/6 (1 - (1 - (z/c)^2)^3), capped at c^2/6."""
    u = np.minimum((z / c) ** 2, 1.0)
    return (c * c / 6.0) * (1.0 - (1.0 - u) ** 3)


def _tukey_weights(z: np.ndarray, c: float) -> np.ndarray:
    """IRLS weights psi(z)/z = (1 - (z/c)^2)^2 on |z| <= c, else 0."""
    u = np.minimum((z / c) ** 2, 1.0)
    return (1.0 - u) ** 2


def _mscale(r: np.ndarray, c: float, b: float, n_params: int, s0: float | None = None) -> float:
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


def _s_steps(
    y: np.ndarray, X: np.ndarray, beta: np.ndarray, c: float, b: float, steps: int, tol: float = 1e-7
) -> tuple[float, np.ndarray]:
    """Up to `steps` IRWLS steps of the S-estimator from `beta` (scale re-solved each step); (scale, beta)."""
    p = X.shape[1]
    s = None
    for _ in range(steps):
        r = y - X @ beta
        s = _mscale(r, c, b, p, s)
        if s <= 0:
            return 0.0, beta
        sw = np.sqrt(_tukey_weights(r / s, c))
        new = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)[0]
        done = np.abs(new - beta).max() <= tol * max(1.0, np.abs(beta).max())
        beta = new
        if done:
            break
    return _mscale(y - X @ beta, c, b, p, s), beta


def s_estimate(y: np.ndarray, X: np.ndarray, breakdown_point: float = 0.5, keep: int = 2) -> tuple[np.ndarray, float]:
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
    cands = sorted((_s_steps(y, X, s, c, b, 2) for s in starts), key=lambda t: t[0])
    refined = [_s_steps(y, X, beta, c, b, 200) for _, beta in cands[:keep]]
    scale, beta = min(refined, key=lambda t: t[0])
    return beta, scale


def fit_mm(y: np.ndarray, X: np.ndarray, settings: MMSettings = MMSettings()) -> Fit:
    """MM-estimate: `s_estimate`, then statsmodels' RLMDetSMM M-step (95 % efficient bisquare) at the fixed S-scale.

    Its R^2 is the robust R^2_w of R's summary.lmrob (`robust_r2`).
    """
    from statsmodels.robust.resistant_linear_model import RLMDetSMM

    y = np.asarray(y, dtype=np.float64)
    beta_s, scale = s_estimate(y, X, settings.breakdown_point)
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
