"""Deterministic starting subsets of the S-estimator, vectorised over a stack of samples (bootstrap replicates).

The MM fit (`robust.fit_mm_batch`) starts its S-estimator from the subsets statsmodels' `RLMDetS` builds
(Hubert, Rousseeuw and Verdonck 2012, "A deterministic algorithm for robust location and scatter"; statsmodels
`robust.covariance._get_detcov_startidx`): the regressors other than the intercept are standardised by median and
MAD, 22 robust scatter estimates are computed (for four truncation quantiles: the truncated Pearson covariance,
its Ledoit-Wolf variant and both iterated to half-sample weights; the raw and the reweighted OGK; tanh, spatial
sign, Spearman and normal-scores correlations), each is orthogonalised, and each start keeps the h observations
of smallest distance. With one regressor there are two starts: the h smallest |z| and the central h of the
sorted z. Here every step runs on arrays of shape (B, n, k) at once, so that one call builds the starts of all
bootstrap samples; statsmodels does it one sample and one estimate at a time (about 0.3 s a sample, more than R's
whole lmrob fit).

The subsets are those of statsmodels 0.15 (tests/test_robust.py compares them with `_get_detcov_startidx`), with
two shortcuts that cannot change a subset: only the eigenvectors of each scatter estimate are used downstream,
so positive scale factors (consistency corrections, the median rescaling) are left out, and the iterated
estimates stop once their half-sample weights repeat (the iteration is then at a fixed point; statsmodels runs
its 100 iterations, its convergence test comparing with the initial matrix). Two quirks are kept as statsmodels
has them: the orthogonalised distance is z' C z with the orthogonalised scatter C itself (statsmodels passes C
where the inverse belongs), and the iterated estimates stop early only when close to their starting matrix.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

GAUSSIAN_3_4 = float(stats.norm.ppf(0.75))  # statsmodels' MAD normalisation


def _median(x: np.ndarray) -> np.ndarray:
    """Median over the observations (axis -2) of (..., n, k)."""
    return np.median(x, axis=-2)


def _mad(x: np.ndarray) -> np.ndarray:
    """statsmodels' `mad` over axis -2: median(|x - median(x)| / 0.6745)."""
    return _mad_last(np.swapaxes(x, -1, -2))


def _mad_last(x: np.ndarray) -> np.ndarray:
    """`_mad` over the last axis."""
    x = np.ascontiguousarray(x)
    return np.median(np.abs(x - np.median(x, axis=-1, keepdims=True)) / GAUSSIAN_3_4, axis=-1)


def _outer(x: np.ndarray) -> np.ndarray:
    """Per-row outer products x x' of x (B, n, k), flattened: (B, n, k * k)."""
    B, n, k = x.shape
    return (x[:, :, :, None] * x[:, :, None, :]).reshape(B, n, k * k)


def _masked_cov(x: np.ndarray, w: np.ndarray, ddof: int = 1, xx: np.ndarray | None = None) -> np.ndarray:
    """Covariance (ddof 1) of the rows of x (B, n, k) where w (B, S, n) is 1, for each of the S masks, as
    (sum w x x' - m mean mean') / (m - ddof) (two matrix products; `xx` = `_outer(x)` when known)."""
    B, n, k = x.shape
    xx = _outer(x) if xx is None else xx
    m = w.sum(-1)[..., None]
    mean = (w @ x) / m
    S2 = (w @ xx).reshape(*w.shape[:2], k, k)
    return (S2 - m[..., None] * mean[..., :, None] * mean[..., None, :]) / (m[..., None] - ddof)


def _corrcoef(x: np.ndarray) -> np.ndarray:
    """Correlation matrices (B, k, k) of the columns of x (B, n, k)."""
    xd = x - x.mean(-2, keepdims=True)
    c = np.einsum("bnk,bnl->bkl", xd, xd)
    d = np.sqrt(np.einsum("bkk->bk", c))
    return c / d[:, :, None] / d[:, None, :]


def _cov(x: np.ndarray) -> np.ndarray:
    """Sample covariances (ddof 1) of the columns of x (B, n, k)."""
    xd = x - x.mean(-2, keepdims=True)
    return np.einsum("bnk,bnl->bkl", xd, xd) / (x.shape[-2] - 1)


def _allclose(a: np.ndarray, b: np.ndarray, rtol: float, atol: float) -> np.ndarray:
    """np.allclose per matrix over the last two axes."""
    return (np.abs(a - b) <= atol + rtol * np.abs(b)).all(axis=(-2, -1))


def usable(C: np.ndarray, rcond: float = 1e-10) -> np.ndarray:
    """Which scatter matrices C (..., k, k) can define distances: finite and not (numerically) singular, the
    smallest eigenvalue above rcond times the largest."""
    fin = np.isfinite(C).all(axis=(-2, -1))
    ev = np.linalg.eigvalsh(np.where(fin[..., None, None], C, 1.0))
    return fin & (ev[..., -1] > 0) & (ev[..., 0] > rcond * ev[..., -1])


def _cov_iter(xs: np.ndarray, init: np.ndarray, maxiter: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """statsmodels' `_cov_iter` with half-sample weights for each of the S initial matrices init (B, S, k, k):
    distances under the current matrix, weight 1 for the half below their median, weighted covariance (ddof 1).
    Stops, per matrix, when close to `init` (statsmodels' test) or when the weights repeat (a fixed point).
    Returns (matrices, ok): not ok where the initial or an iterated matrix is singular (`usable`)."""
    cov = init.copy()
    B, S, k = init.shape[:3]
    xx = _outer(xs)
    ok = usable(init)
    active = ok.copy()
    w_old = np.zeros((B, S, xs.shape[1]), dtype=bool)
    for _ in range(maxiter):
        b, s = np.nonzero(active)
        if len(b) == 0:
            break
        inv = np.linalg.inv(cov[b, s]).reshape(len(b), k * k, 1)
        dist = (xx[b] @ inv)[..., 0]  # x' C^-1 x of every row
        w = dist < np.percentile(dist, 50, axis=-1)[:, None]
        new = _masked_cov(xs[b], w[:, None].astype(np.float64), 1, xx[b])[:, 0]
        good = usable(new)
        done = _allclose(new, init[b, s], 1e-6, 1e-14) | (w == w_old[b, s]).all(-1) | ~good
        cov[b, s], w_old[b, s] = new, w
        ok[b[~good], s[~good]] = False
        active[b[done], s[done]] = False
    return cov, ok


def _ogk(xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """statsmodels' `cov_ogk` (2 Gnanadesikan-Kettenring steps with MAD, reweighted at the chi2 0.9 quantile):
    (reweighted covariance, raw covariance), both up to a positive factor."""
    B, n, k = xs.shape
    z = xs
    transf0 = np.broadcast_to(np.eye(k), (B, k, k))
    iu, ju = np.tril_indices(k, -1)
    for _ in range(2):
        scale = _mad(z)
        zs = z / scale[:, None, :]
        corr = np.broadcast_to(np.eye(k), (B, k, k)).copy()
        gk = (_mad(zs[:, :, iu] + zs[:, :, ju]) ** 2 - _mad(zs[:, :, iu] - zs[:, :, ju]) ** 2) / 4
        corr[:, iu, ju] = gk
        corr[:, ju, iu] = gk
        evecs = np.linalg.eigh(corr)[1]
        z = zs @ evecs
        transf0 = transf0 @ (evecs * scale[:, :, None])
    scale_z = _mad(z)
    cov_raw = (transf0 * (scale_z**2)[:, None, :]) @ transf0.transpose(0, 2, 1)
    loc_z = _median(z)
    d = (((z - loc_z[:, None]) / scale_z[:, None]) ** 2).sum(-1)
    cutoff = np.median(d, axis=-1) / stats.chi2.ppf(0.5, k) * stats.chi2.isf(0.1, k)
    keep = (d <= cutoff[:, None]).astype(np.float64)
    return _masked_cov(xs, keep[:, None], ddof=1)[:, 0], cov_raw


def _starting_scatters(xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 22 starting scatter matrices (B, 22, k, k) of statsmodels' `_cov_starting`, in its order, up to positive
    factors: per truncation quantile the truncated covariance, its iteration, the Ledoit-Wolf variant and its
    iteration; then OGK reweighted and raw, tanh, spatial sign, Spearman and normal-scores correlations. Also
    which are `usable` (B, 22): on heavily duplicated samples the smallest truncation set (0.4 % of the rows) can
    hold fewer than k + 1 distinct rows, its matrices singular or empty (statsmodels then fails the whole fit)."""
    B, n, k = xs.shape
    d = (xs * xs).sum(-1)
    percentiles = [(k + 2) / n * 100 * 2, 25, 50, 85]
    cutoffs = np.percentile(d, percentiles, axis=-1)  # (4, B)
    mask = (d[:, None, :] < cutoffs.T[:, :, None]).astype(np.float64)  # (B, 4, n)
    m = mask.sum(-1)
    factors = np.array([_trunc_factor(p / 100, k) for p in percentiles])
    with np.errstate(invalid="ignore", divide="ignore"):  # an empty truncation set gives NaN: not usable
        c0 = _masked_cov(xs, mask, ddof=1)
        emp = np.einsum("bsn,bnk,bnl->bskl", mask, xs, xs) / m[..., None, None]  # Ledoit-Wolf around 0
        mu = np.einsum("bskk->bs", emp) / k
        delta = ((emp - mu[..., None, None] * np.eye(k)) ** 2).sum((-2, -1)) / k
        x2 = xs**2
        beta = (np.einsum("bsn,bnk,bnl->bskl", mask, x2, x2) / m[..., None, None] - emp**2).sum((-2, -1)) / (k * m)
        c02 = (np.minimum(beta, delta) / delta)[..., None, None] * emp
        inits = np.stack([c0, c02], axis=2) * factors[None, :, None, None, None]  # (B, 4, 2, k, k)
    iters, it_ok = _cov_iter(xs, inits.reshape(B, 8, k, k))
    iters, it_ok = iters.reshape(B, 4, 2, k, k), it_ok.reshape(B, 4, 2)
    per_q = np.stack([inits[:, :, 0], iters[:, :, 0], inits[:, :, 1], iters[:, :, 1]], axis=2).reshape(B, 16, k, k)
    init_ok = usable(inits)
    ok_q = np.stack([init_ok[:, :, 0], it_ok[:, :, 0], init_ok[:, :, 1], it_ok[:, :, 1]], axis=2).reshape(B, 16)
    ogk, ogk_raw = _ogk(xs)
    ranks = stats.rankdata(xs, axis=1)
    norm = np.sqrt((xs**2).sum(-1))[:, :, None]
    sign = np.divide(xs, norm, out=np.zeros_like(xs), where=norm > 0)  # a row at the centre: 0 (statsmodels: NaN)
    rest = [
        ogk,
        ogk_raw,
        _corrcoef(np.tanh(xs)),
        _cov(sign),
        _corrcoef(ranks),
        _corrcoef(stats.norm.ppf(ranks / (n + 1))),
    ]
    rest = np.stack(rest, axis=1)
    return np.concatenate([per_q, rest], axis=1), np.concatenate([ok_q, usable(rest)], axis=1)


def _trunc_factor(frac: float, k: int) -> float:
    """statsmodels' `coef_normalize_cov_truncated`: the consistency factor of a covariance truncated at frac."""
    return 1 / (stats.chi2.cdf(stats.chi2.ppf(frac, k), k + 2) / frac)


def start_subsets(Z: np.ndarray, h: int) -> tuple[np.ndarray, np.ndarray]:
    """(B, S, h) row indices of the deterministic starting subsets of each sample's regressors Z (B, n, k), the
    intercept column left out: S = 2 for one regressor, 22 for more (statsmodels `_get_detcov_startidx`); and
    (B, S) whether each start is usable (its scatter matrix finite and not singular; statsmodels raises)."""
    Z = np.asarray(Z, dtype=np.float64)
    B, n, k = Z.shape
    z = (Z - _median(Z)[:, None]) / _mad(Z)[:, None]
    if k == 1:
        z1 = z[..., 0]
        first = np.argpartition(np.abs(z1), h, axis=-1)[:, :h]
        tail = (n - h) // 2
        return np.stack([first, np.argsort(z1, axis=-1)[:, tail : tail + h]], axis=1), np.ones((B, 2), bool)
    C, ok = _starting_scatters(z - _median(z)[:, None])
    evecs = np.linalg.eigh(np.where(ok[..., None, None], C, np.eye(k)))[1]  # (B, S, k, k)
    W = np.swapaxes(evecs, -1, -2) @ np.swapaxes(z, -1, -2)[:, None]  # (B, S, k, n): e_l' z
    s2 = _mad_last(W) ** 2  # (B, S, k)
    d = np.einsum("bsk,bskn->bsn", s2, W * W)
    return np.argpartition(d, h, axis=-1)[..., :h], ok
