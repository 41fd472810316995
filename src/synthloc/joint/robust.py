"""Regression estimators for the joint model: OLS, and the robust MM-estimator with its robust R^2_w.

Pure statistics on a response vector y and a design matrix X (numpy, scipy; statsmodels only for the bisquare
tuning tables): nothing here knows about overlap, descriptors or the paper's formulas; `joint` builds the
designs and calls `fit_ols_batch` / `fit_mm_batch`, which fit a stack of B samples (the bootstrap samples) at
once and return a `FitBatch` (`fit_ols` / `fit_mm`: one sample, a `Fit`). Kept apart from the model so that the
estimator can be checked on its own.

MM-estimator: it reproduces the defaults of R's `robustbase::lmrob` (the classic MM-estimator of Yohai 1987,
`setting` not "KS2014"): an S-estimate of 50 % breakdown with Tukey's bisquare, started from statsmodels'
deterministic starting sets (Hubert et al. 2012, `robust_starts`; R draws random subsamples instead) and refined
with robustbase's scale equation sum rho(r/s) / (n - p) = b (`s_estimate_batch`); then statsmodels' RLM M-step
with the S-scale held fixed and the bisquare tuned to 95 % Gaussian efficiency (`fit_mm_batch`). Its R^2 is the
robust R^2_w of Renaud and Victoria-Feser (2010) with the correction R's `summary.lmrob` applies (`robust_r2`,
`lmrob_correction`).

Vectorised: every step works on all samples (and all starts of a sample) at once, weighted least squares as one
matrix product with the per-row outer products (`_Stack`), the M-scale by Newton's method (`mscale`). It gives
the per-sample statsmodels implementation it replaced (`robust_reference`, ~0.3-0.4 s a fit of 2,000 pairs,
R's lmrob 0.13-0.21 s) to ~1e-8 at ~0.03-0.05 s a fit: the same starting subsets, the same S-steps, and the M-step
stopping where statsmodels' RLM stops (its criterion reproduced); one difference: a sample whose smallest
starting subsets are degenerate (a block-bootstrap sample of a short sequence repeats pairs so often that the
0.4 % truncation set holds fewer than 3 distinct rows) loses those starts instead of failing (statsmodels raised
"Singular matrix" or a ZeroDivisionError, and the fit was NaN).

How it was checked (tests/test_robust.py): on the stackloss data, `fit_mm` gives R's
`summary(lmrob(stack.loss ~ ., data = stackloss))` (robustbase's tests/lmrob-data.Rout.save) to four digits:
coefficients, scale 1.912, R^2 0.9593 and adjusted R^2 0.9521; on two committed 2,000-pair bootstrap samples of
calibration pairs (tests/data/) it gives R 4.2 / robustbase 0.95 lmrob's coefficients, scale and R^2 to four
decimals for the paper's five models; `lmrob_correction` gives the 1.207617 that robustbase hard-codes, and
`robust_r2` with R's published fit plugged in gives R's R^2 values. R's random starts can find a lower S-scale
than the deterministic ones: of 250 realistic fits (50 block-bootstrap samples of three sequences x 5 models)
229 agreed with lmrob to 5e-5 and 231 to 1e-4; on 14 of the others lmrob found a smaller S-scale (a better
S-estimate than these starts reach), on 4 lmrob did not converge.
"""

from __future__ import annotations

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


@dataclass
class FitBatch:
    """Fits of B samples: params, bse, pvalues (B, p); r2, adj_r2, scale, converged (B,); `error` says why a
    sample has no fit (its values NaN), empty where it has one."""

    params: np.ndarray
    bse: np.ndarray
    pvalues: np.ndarray
    r2: np.ndarray
    adj_r2: np.ndarray
    scale: np.ndarray
    converged: np.ndarray
    error: list

    def fit(self, b: int) -> Fit:
        """Sample b as a Fit."""
        return Fit(
            self.params[b],
            self.bse[b],
            self.pvalues[b],
            float(self.r2[b]),
            float(self.adj_r2[b]),
            float(self.scale[b]),
            bool(self.converged[b]),
        )

    @staticmethod
    def failed(B: int, p: int, error: str) -> FitBatch:
        """B samples without a fit (NaN values, `error` the reason)."""
        nan2, nan1 = np.full((B, p), np.nan), np.full(B, np.nan)
        return FitBatch(nan2, nan2.copy(), nan2.copy(), nan1, nan1.copy(), nan1.copy(), np.zeros(B, bool), [error] * B)

    @staticmethod
    def concat(parts: list[FitBatch]) -> FitBatch:
        cat = [np.concatenate([getattr(p, f) for p in parts]) for f in ("params", "bse", "pvalues", "r2")]
        rest = [np.concatenate([getattr(p, f) for p in parts]) for f in ("adj_r2", "scale", "converged")]
        return FitBatch(*cat, *rest, [e for p in parts for e in p.error])


def fit_ols(y: np.ndarray, X: np.ndarray) -> Fit:
    """Ordinary least squares with the usual R^2 and adjusted R^2 (`fit_ols_batch` of one sample)."""
    return fit_ols_batch(np.asarray(y)[None], np.asarray(X)[None]).fit(0)


def fit_ols_batch(y: np.ndarray, X: np.ndarray) -> FitBatch:
    """Ordinary least squares of B samples y (B, n), X (B, n, p) at once, as statsmodels' OLS reports it:
    t-test p-values on n - p degrees of freedom, R^2 about the mean (the designs have an intercept)."""
    from scipy import stats

    y, X = _as_stack(y, X)
    B, n, p = X.shape
    XtX_inv = np.linalg.pinv(np.einsum("bnp,bnq->bpq", X, X))
    params = np.einsum("bpq,bnq,bn->bp", XtX_inv, X, y)
    r = y - np.einsum("bnp,bp->bn", X, params)
    df = n - np.linalg.matrix_rank(X)
    s2 = (r * r).sum(1) / df
    bse = np.sqrt(s2[:, None] * np.einsum("bpp->bp", XtX_inv))
    with np.errstate(invalid="ignore", divide="ignore"):
        pvalues = 2 * stats.t.sf(np.abs(params / bse), df[:, None])
    tss = ((y - y.mean(1, keepdims=True)) ** 2).sum(1)
    r2 = 1 - (r * r).sum(1) / tss
    adj = 1 - (n - 1) / df * (1 - r2)
    return FitBatch(params, bse, pvalues, r2, adj, np.sqrt(s2), np.ones(B, dtype=bool), [""] * B)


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
    r2, adj = robust_r2_batch(
        np.asarray(y)[None], np.asarray(fitted)[None], np.asarray(weights)[None], correction, n_params, intercept
    )
    return float(r2[0]), float(adj[0])


def robust_r2_batch(
    y: np.ndarray, fitted: np.ndarray, weights: np.ndarray, correction: float, n_params: int, intercept: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """`robust_r2` of each row of y, fitted, weights (B, n): (R^2 (B,), adjusted R^2 (B,))."""
    y = np.asarray(y, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    resid = y - np.asarray(fitted, dtype=np.float64)
    ybar = (w * y).sum(-1, keepdims=True) / w.sum(-1, keepdims=True) if intercept else 0.0
    yMy = (w * (y - ybar) ** 2).sum(-1)
    rMr = (w * resid**2).sum(-1)
    r2 = (yMy - rMr) / (yMy + rMr * (correction - 1))
    n = y.shape[-1]
    adj = 1 - (1 - r2) * ((n - int(intercept)) / (n - n_params))
    return r2, adj


# -- MM-estimator -------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MMSettings:
    """The MM-estimator's settings, written into the outputs."""

    efficiency: float = 0.95
    breakdown_point: float = 0.5

    def describe(self) -> dict:
        from importlib.metadata import version

        c_s, _, c_mm = _tuning(self.breakdown_point, self.efficiency)
        return {
            "estimator": "MM: S-estimate, then the M-step of statsmodels' RLMDetSMM (RLM IRLS) with the S-scale "
            "fixed; vectorised over bootstrap samples (synthloc.robust)",
            "norm": "Tukey bisquare",
            "s_start": "S-estimator from statsmodels' deterministic starts (Hubert et al. 2012), best 2 refined "
            "to convergence; scale equation sum rho(r/s)/(n-p) = b as robustbase; starts with a singular "
            "scatter dropped",
            "breakdown_point": self.breakdown_point,
            "c_s": round(c_s, 6),
            "efficiency": self.efficiency,
            "c_mm": round(c_mm, 6),
            "robust_r2": "R^2_w of Renaud & Victoria-Feser (2010) as summary.lmrob; adjusted by (n-1)/(n-p)",
            "r2_correction": round(lmrob_correction(c_mm), 6),
            "pvalues": "normal approximation on statsmodels' RLM H1 covariance",
            "statsmodels": version("statsmodels"),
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


# statsmodels' TukeyBiweight().get_tuning values for the default settings, so that a fit job need not import
# statsmodels (0.8 s a process, 14 joint jobs a default run); tests/test_robust.py checks them against it.
S_TUNING = {0.5: (1.547645, 0.1996)}  # breakdown point -> (c, b) of the S-step
MM_TUNING = {0.95: 4.685065}  # efficiency -> c of the M-step


@cache
def _tuning(breakdown_point: float, efficiency: float) -> tuple[float, float, float]:
    """(c of the S-step, its scale constant b, c of the M-step) from statsmodels' bisquare tables (the default
    settings' values from S_TUNING / MM_TUNING, any other from statsmodels itself)."""
    if breakdown_point in S_TUNING and efficiency in MM_TUNING:
        return (*S_TUNING[breakdown_point], MM_TUNING[efficiency])
    import statsmodels.robust.norms as rnorms

    t = rnorms.TukeyBiweight()
    c_s, _, b = t.get_tuning(bp=breakdown_point)
    return float(c_s), float(b), float(t.get_tuning(eff=efficiency)[0])


# -- batched linear algebra ---------------------------------------------------------------------------------------
def _solve(A: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve stacks of p x p systems A x = rhs (..., p); the pseudo-inverse (statsmodels' minimum-norm least
    squares) where a matrix is singular."""
    try:
        return np.linalg.solve(A, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return np.einsum("...ij,...j->...i", np.linalg.pinv(A), rhs)


class _Stack:
    """B samples y (B, n), X (B, n, p) with the per-observation products x x' and x y, so that the weighted least
    squares of S weight vectors per sample is one matrix product: X'WX = w @ (x x'), X'Wy = w @ (x y)."""

    def __init__(self, y: np.ndarray, X: np.ndarray):
        self.y, self.X = y, X
        self.B, self.n, self.p = X.shape
        self.XX = (X[:, :, :, None] * X[:, :, None, :]).reshape(self.B, self.n, self.p * self.p)
        self.Xy = X * y[:, :, None]

    def wls(self, w: np.ndarray, rows=slice(None)) -> np.ndarray:
        """Coefficients (A, S, p) of the weights w (A, S, n) on the samples `rows`."""
        A = (w @ self.XX[rows]).reshape(*w.shape[:2], self.p, self.p)
        return _solve(A, w @ self.Xy[rows])

    def resid(self, beta: np.ndarray, rows=slice(None)) -> np.ndarray:
        """Residuals (A, S, n) of coefficients beta (A, S, p) on the samples `rows`."""
        return self.y[rows][:, None] - beta @ self.X[rows].transpose(0, 2, 1)


def mscale(r: np.ndarray, c: float, b: float, n_params: int, s0: np.ndarray | None = None) -> np.ndarray:
    """The M-scale s of each row of r (..., n) solving sum rho(r/s) / (n - p) = b (robustbase's normalisation).

    Newton's method on log s (a few steps instead of the ~30 of the fixed-point iteration), kept inside a bracket
    of the root: sum rho(r/s) falls with s, so the root is unique and the method changes only how fast it is
    reached. Starts at s0, else median |r| / 0.6745 (the mean |r| when that is 0); all residuals 0: scale 0."""
    r = np.asarray(r, dtype=np.float64)
    shape = r.shape[:-1]
    a2 = (r * r).reshape(-1, r.shape[-1]) / (c * c)  # (r / c)^2: u = a2 / s^2
    target = (a2.shape[1] - n_params) * b * 6.0 / (c * c)  # in units of rho(inf) = c^2 / 6
    if s0 is None:
        s = np.sqrt(np.median(a2, axis=1)) * c / 0.6745
        s = np.where(s > 0, s, np.sqrt(a2).mean(axis=1) * c)
    else:
        s = np.asarray(s0, dtype=np.float64).reshape(-1).copy()
    ok = s > 0
    t = np.log(np.where(ok, s, 1.0))  # log s
    lo, hi = np.full(len(s), -np.inf), np.full(len(s), np.inf)  # bracket of log s
    rows = np.flatnonzero(ok)
    for _ in range(100):
        if len(rows) == 0:
            break
        tr = t[rows]
        u = np.minimum(a2[rows] * np.exp(-2 * tr)[:, None], 1.0)
        v = 1.0 - u
        f = (1.0 - v**3).sum(1) - target  # > 0: s too small
        g = 6.0 * (u * v * v).sum(1)  # -d f / d log s
        lo[rows] = np.where(f > 0, np.maximum(lo[rows], tr), lo[rows])
        hi[rows] = np.where(f <= 0, np.minimum(hi[rows], tr), hi[rows])
        step = np.clip(np.divide(f, g, out=np.sign(f), where=g > 0), -1.0, 1.0)  # all beyond c: a unit step
        new = tr + step
        lr, hr = lo[rows], hi[rows]
        outside = (new <= lr) | (new >= hr)
        new = np.where(outside & np.isfinite(lr) & np.isfinite(hr), (lr + hr) / 2, new)
        done = np.abs(new - tr) < 1e-13
        t[rows] = new
        rows = rows[~done]
    return np.where(ok, np.exp(t), 0.0).reshape(shape)


# -- MM-estimator, vectorised over samples -------------------------------------------------------------------------
def _as_stack(y: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y, X = np.asarray(y, dtype=np.float64), np.asarray(X, dtype=np.float64)
    if X.ndim != 3 or y.shape != X.shape[:2]:
        raise ValueError(f"need y (B, n) and X (B, n, p), got {y.shape} and {X.shape}")
    return y, X


def _s_steps(st: _Stack, beta: np.ndarray, c: float, b: float, steps: int, tol: float = 1e-7):
    """Up to `steps` IRWLS steps of the S-estimator from each start beta (B, S, p), the scale re-solved each step,
    each start stopping when its coefficients move by <= tol (relative): (scale (B, S), beta (B, S, p))."""
    beta = beta.copy()
    s = mscale(st.resid(beta), c, b, st.p)
    active = s > 0
    for it in range(steps):
        rows = np.flatnonzero(active.any(1))  # samples with a start still moving (all their starts computed)
        if len(rows) == 0:
            break
        br, act = beta[rows], active[rows]
        r = st.resid(br, rows)
        sr = mscale(r, c, b, st.p, s[rows]) if it > 0 else s[rows]
        zero = ~(sr > 0)
        new = st.wls(_tukey_weights(r / np.where(zero, 1.0, sr)[..., None], c), rows)
        tol_b = tol * np.maximum(1.0, np.abs(br).max(-1))
        moved = np.abs(new - br).max(-1) > tol_b
        upd = act & ~zero
        br[upd] = new[upd]
        s[rows] = np.where(act, sr, s[rows])
        beta[rows], active[rows] = br, act & moved & ~zero
    return mscale(st.resid(beta), c, b, st.p, np.where(s > 0, s, 1.0)) * (s > 0), beta


def s_estimate_batch(y: np.ndarray, X: np.ndarray, breakdown_point: float = 0.5, keep: int = 2, stack=None):
    """S-estimates of regression (Tukey bisquare, given breakdown point) of B samples: (beta (B, p), scale (B,)).

    From the deterministic starting subsets (`robust_starts.start_subsets`, statsmodels' `RLMDetS` sets; least
    squares on each), every start takes two IRWLS steps; the `keep` with the smallest scale are refined to
    convergence, as robustbase's fast-S refines its best candidates. The scale equation is robustbase's,
    sum rho(r/s) / (n - p) = b, so the result matches R's lmrob S-step."""
    from .robust_starts import start_subsets

    y, X = _as_stack(y, X)
    st = stack or _Stack(y, X)
    B, n, p = X.shape
    c, b, _ = _tuning(breakdown_point, 0.95)
    idx, ok = start_subsets(X[:, :, 1:], max(n // 2 + 1, p + 1))  # (B, S, h), (B, S)
    w = np.zeros((B, idx.shape[1], n))
    np.put_along_axis(w, idx, 1.0, axis=2)  # least squares on each subset
    scale, beta = _s_steps(st, st.wls(w), c, b, 2)
    best = np.argsort(np.where(ok, scale, np.inf), axis=1, kind="stable")[:, :keep]  # unusable starts last
    scale, beta = _s_steps(st, np.take_along_axis(beta, best[..., None], 1), c, b, 200)
    k = np.argmin(scale, axis=1)
    return beta[np.arange(B), k], scale[np.arange(B), k]


def _m_step(st: _Stack, beta: np.ndarray, scale: np.ndarray, c: float, tol: float = 1e-8, maxiter: int = 50):
    """statsmodels' RLM IRLS with the scale fixed (its M-step of RLMDetSMM), for B samples at once: bisquare
    weights r/s, weighted least squares, until the criterion changes by <= tol or `maxiter` iterations.

    The criterion is statsmodels' "deviance" as it computes it: sum rho(r / v) with v = sum w r^2 / (n - p), the
    weighted residual variance of the last least-squares step (w = 1 at the start), not the fixed scale s; kept
    so that the fits stop where statsmodels' stop. Returns (beta (B, p), iterations (B,)) with statsmodels'
    iteration count (converged when < maxiter)."""
    beta = beta[:, None].copy()  # (B, 1, p)
    df = st.n - st.p
    r = st.resid(beta)
    dev = _tukey_rho_sm(r / ((r * r).sum(-1, keepdims=True) / df), c).sum(-1)
    iters = np.ones(st.B, dtype=int)
    rows = np.arange(st.B)
    while len(rows):
        w = _tukey_weights(r[rows] / scale[rows, None, None], c)
        beta[rows] = st.wls(w, rows)
        rr = st.resid(beta[rows], rows)
        r[rows] = rr
        new = _tukey_rho_sm(rr / ((w * rr * rr).sum(-1, keepdims=True) / df), c).sum(-1)
        iters[rows] += 1
        done = (~(np.abs(new - dev[rows]) > tol))[:, 0] | (iters[rows] >= maxiter)
        dev[rows] = new
        rows = rows[~done]
    return beta[:, 0], iters


def _tukey_rho_sm(z: np.ndarray, c: float) -> np.ndarray:
    """statsmodels' TukeyBiweight.rho exactly as it computes it (its deviance criterion)."""
    f = c * c / 6.0
    return -((1 - (z / c) ** 2) ** 3) * (np.abs(z) <= c) * f + f


def fit_mm_batch(y: np.ndarray, X: np.ndarray, settings: MMSettings = MMSettings(), chunk_mb: float = 64) -> FitBatch:
    """MM-estimates of B samples y (B, n), X (B, n, p) at once, in chunks of samples within `chunk_mb`.

    `s_estimate_batch`, then statsmodels' RLM M-step at the fixed S-scale (`_m_step`, bisquare tuned to
    `settings.efficiency`); standard errors from statsmodels' H1 covariance (normal p-values); R^2 the robust
    R^2_w of R's summary.lmrob (`robust_r2`). A sample whose S-scale is 0 gets NaN and an `error`."""
    y, X = _as_stack(y, X)
    B, n, p = X.shape
    per_sample = 22 * n * p * 8 * 3 / 2**20
    step = max(1, int(chunk_mb // max(per_sample, 1e-9)))
    if B > step:
        return FitBatch.concat([fit_mm_batch(y[k : k + step], X[k : k + step], settings) for k in range(0, B, step)])
    c = _tuning(settings.breakdown_point, settings.efficiency)[2]
    st = _Stack(y, X)
    beta_s, scale = s_estimate_batch(y, X, settings.breakdown_point, stack=st)
    bad = ~(scale > 0)
    safe = np.where(bad, 1.0, scale)
    params, iters = _m_step(st, beta_s, safe, c)
    r = st.resid(params[:, None])[:, 0]
    z = r / safe[:, None]
    inside = np.abs(z) <= c
    u = (z / c) ** 2
    psi = z * (1 - u) ** 2 * inside
    dpsi = inside * ((1 - u) ** 2 - 4 * z**2 / c**2 * (1 - u))
    m = dpsi.mean(1)
    kk = 1 + p / n * dpsi.var(1) / m**2
    XtX_inv = np.linalg.pinv(np.einsum("bnp,bnq->bpq", X, X))
    var = (kk**2 * (psi**2).sum(1) * safe**2 / (n - p) / m**2)[:, None] * np.einsum("bpp->bp", XtX_inv)
    with np.errstate(invalid="ignore", divide="ignore"):
        bse = np.sqrt(var)
        pvalues = 2 * _norm_sf(np.abs(params / bse))
    r2, adj = robust_r2_batch(y, y - r, _tukey_weights(z, c), lmrob_correction(c), p)
    out = FitBatch(params, bse, pvalues, r2, adj, scale, iters < 50, [""] * B)
    for k in np.flatnonzero(bad):
        for f in ("params", "bse", "pvalues"):
            getattr(out, f)[k] = np.nan
        out.r2[k] = out.adj_r2[k] = out.scale[k] = np.nan
        out.converged[k] = False
        out.error[k] = "S-scale is zero (more than half the observations fitted exactly)"
    return out


def _norm_sf(x: np.ndarray) -> np.ndarray:
    """Standard normal upper tail."""
    from scipy.special import ndtr

    return ndtr(-x)


def s_estimate(y: np.ndarray, X: np.ndarray, breakdown_point: float = 0.5, keep: int = 2) -> tuple[np.ndarray, float]:
    """`s_estimate_batch` of one sample: (beta, scale)."""
    beta, scale = s_estimate_batch(np.asarray(y)[None], np.asarray(X)[None], breakdown_point, keep)
    return beta[0], float(scale[0])


def fit_mm(y: np.ndarray, X: np.ndarray, settings: MMSettings = MMSettings()) -> Fit:
    """`fit_mm_batch` of one sample; ValueError when its S-scale is zero."""
    f = fit_mm_batch(np.asarray(y)[None], np.asarray(X)[None], settings)
    if f.error[0]:
        raise ValueError(f.error[0])
    return f.fit(0)
