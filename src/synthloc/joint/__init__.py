"""The joint depth-intensity model of Sizikova et al. (2016, section 3.4): overlap O regressed on descriptor distances.

For every pair of frames (p, q) of a calibration sequence with |p - q| > 1, D = ||d_p - d_q|| (depth descriptors),
I = ||i_p - i_q|| (intensity descriptors) and the true 3D overlap O. The paper's models O ~ D, O ~ I, O ~ D + I,
O ~ D + I + D:I (its eq. 2) and O ~ I + D:I are each fitted by ordinary least squares and by a robust MM-estimator
on balanced bootstrap samples (half the pairs overlapping, O >= 0.3, half not). The mean coefficients of the
bootstrap fits are what evaluation scores pairs with (`predict`).

The joint stage is this package, one module a rule:
- here (rule fit_joint_model): the model: formulas, calibration pairs, the balanced bootstrap, the fits' summaries;
- `per_sequence` (rule fit_joint_per_sequence): how the calibrated model transfers to other sequences;
- `summary` (rule summarise_joint): the calibrated model from the per-model fits;
- `robust` (with `robust_starts`, and `robust_reference` for the tests): the estimators (OLS, and the MM-estimator
  as R's lmrob computes it, with its robust R^2_w), which know nothing of overlap.
The pairs and the checked descriptor / overlap files come from `pairs` and `contracts` (shared with `evaluate`).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..contracts import descriptors as descriptor_files
from ..contracts import overlap as overlap_file
from ..contracts.joint_models import ESTIMATORS, INTENSITY_METHODS
from ..pairs import distance_matrix, pair_index
from ..utils import SynthlocError, atomic_write, stable_seed
from .robust import FitBatch, MMSettings, fit_mm_batch, fit_ols_batch

log = logging.getLogger("synthloc.joint")

TERMS = ("D", "I", "D:I")
PAPER_MODELS = ("D", "I", "D + I", "D + I + D:I", "I + D:I")
# The paper's mean adjusted R^2 (section 4): O ~ D, O ~ I (estimator not stated), O ~ I + D:I by OLS and by MM.
PAPER_ADJ_R2 = {
    ("D", "OLS"): 0.30,
    ("D", "MM"): 0.30,
    ("I", "OLS"): 0.68,
    ("I", "MM"): 0.68,
    ("I + D:I", "OLS"): 0.69,
    ("I + D:I", "MM"): 0.70,
}


# -- formulas ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Formula:
    """A model O ~ 1 + terms, the terms drawn from D, I and D:I (in that canonical order)."""

    terms: tuple[str, ...]

    @property
    def text(self) -> str:
        """Canonical right-hand side, e.g. 'D + I + D:I'."""
        return " + ".join(self.terms)

    @property
    def slug(self) -> str:
        """A file-name form: 'D_I_DxI'."""
        return "_".join(t.replace(":", "x") for t in self.terms)

    @property
    def names(self) -> tuple[str, ...]:
        return ("Intercept", *self.terms)

    def design(self, D: np.ndarray, I: np.ndarray) -> np.ndarray:
        """The design matrix [1, terms...] for distance arrays D and I (any equal shapes; rows = flattened)."""
        D = np.asarray(D, dtype=np.float64).ravel()
        I = np.asarray(I, dtype=np.float64).ravel()
        cols = {"D": D, "I": I, "D:I": D * I}
        return np.column_stack([np.ones_like(D)] + [cols[t] for t in self.terms])


def parse_formula(text: str, key: str = "joint.models") -> Formula:
    """Parse 'D + I + D:I' (optionally 'O ~ ...'; 'D*I' expands to D + I + D:I; 'I:D' means D:I)."""
    rhs = text.split("~", 1)[1] if "~" in text else text
    if "~" in text and text.split("~", 1)[0].strip() not in ("O", ""):
        raise SynthlocError(f"config key {key}: model {text!r}: the response must be O")
    found: set[str] = set()
    for raw in rhs.split("+"):
        term = re.sub(r"\s+", "", raw)
        if term in ("D*I", "I*D"):
            new = {"D", "I", "D:I"}
        elif term in ("D:I", "I:D", "DxI", "D×I"):
            new = {"D:I"}
        elif term in ("D", "I"):
            new = {term}
        else:
            raise SynthlocError(
                f"config key {key}: model {text!r}: unknown term {raw.strip()!r} (terms are D, I, D:I, or D*I)"
            )
        if new & found and len(new) == 1:
            raise SynthlocError(f"config key {key}: model {text!r}: term {term!r} appears twice")
        found |= new
    return Formula(tuple(t for t in TERMS if t in found))


def model_set(models: Sequence[str], eval_models: Sequence[str]) -> dict[str, Formula]:
    """slug -> Formula for every model to fit: `models` plus any `eval_models` not among them."""
    out: dict[str, Formula] = {}
    for key, texts in (("joint.models", models), ("joint.eval_models", eval_models)):
        for t in texts:
            f = parse_formula(t, key)
            out.setdefault(f.slug, f)
    if not out:
        raise SynthlocError("config key joint.models: no model to fit")
    return out


# -- calibration pairs ------------------------------------------------------------------------------------------
def calibration_pairs(
    depth: Sequence[str], intensity: Sequence[str], overlap: Sequence[str], names: Sequence[str] | None = None
) -> pd.DataFrame:
    """Pairs (|i - j| > 1) of the calibration sequences: columns sequence, i, j, D, I, O."""
    if not (len(depth) == len(intensity) == len(overlap)) or not depth:
        raise SynthlocError(
            "joint model: need depth, intensity and overlap files for at least one calibration "
            "sequence (config roles.calibration or a dataset with role calibration)"
        )
    names = list(names) if names is not None else [str(Path(p).parent) for p in overlap]
    frames = []
    for name, dp, ip, op in zip(names, depth, intensity, overlap):
        O = overlap_file.read_pairs(op)
        n = O.shape[0]
        Dm = distance_matrix(descriptor_files.read_matrix(dp, n))
        Im = distance_matrix(descriptor_files.read_matrix(ip, n))
        i, j = pair_index(n)
        frames.append(pd.DataFrame({"sequence": name, "i": i, "j": j, "D": Dm[i, j], "I": Im[i, j], "O": O[i, j]}))
        log.info("calibration %s: %d frames, %d pairs", name, n, len(i))
    return pd.concat(frames, ignore_index=True)


# -- bootstrap ---------------------------------------------------------------------------------------------------
def bootstrap_indices(
    O: np.ndarray, n_bootstrap: int, n_pairs: int, threshold: float, seed: int, frames: FrameBlocks | None = None
) -> np.ndarray:
    """(n_bootstrap, n_pairs) row indices into O: each row half overlapping (O >= threshold), half not.

    Drawn with replacement; iteration b uses the seed stable_seed(seed, 'joint', 'bootstrap', b), so the first k
    samples do not depend on n_bootstrap and every model is fitted on the same samples. With `frames` the
    sample respects how the pairs were drawn: replicate b first draws each sequence's frames by a moving-block
    bootstrap (blocks of consecutive frames), then pairs with probability proportional to m_i m_j, how often
    both their frames were drawn; so the spread of the fits reflects that ~7,000 pairs come from ~120
    correlated frames, not from 7,000 independent draws.
    """
    O = np.asarray(O)
    pos = np.flatnonzero(O >= threshold)
    neg = np.flatnonzero(O < threshold)
    if len(pos) == 0 or len(neg) == 0:
        raise SynthlocError(
            f"joint model: the calibration pairs have {len(pos)} overlapping (O >= {threshold}) "
            f"and {len(neg)} other pairs; the balanced bootstrap needs both"
        )
    n_pos = n_pairs // 2
    out = np.empty((n_bootstrap, n_pairs), dtype=np.int64)
    for b in range(n_bootstrap):
        g = np.random.default_rng(stable_seed(seed, "joint", "bootstrap", b))
        w = frames.weights(g) if frames is not None else None
        out[b, :n_pos] = _choice(g, pos, n_pos, w)
        out[b, n_pos:] = _choice(g, neg, n_pairs - n_pos, w)
    return out


def _choice(g: np.random.Generator, rows: np.ndarray, k: int, w: np.ndarray | None) -> np.ndarray:
    if w is None:
        return g.choice(rows, k, replace=True)
    p = w[rows]
    if p.sum() <= 0:  # no frame of this half was drawn: fall back to the half's pairs alike
        return g.choice(rows, k, replace=True)
    return g.choice(rows, k, replace=True, p=p / p.sum())


@dataclass(frozen=True)
class FrameBlocks:
    """Which sequence and frames each calibration pair joins, and each sequence's bootstrap block length."""

    seq: np.ndarray  # (P,) sequence number of each pair
    i: np.ndarray
    j: np.ndarray
    n_frames: tuple  # per sequence
    block: tuple  # per sequence, frames

    def weights(self, g: np.random.Generator) -> np.ndarray:
        """Pair weights m_i m_j of one replicate: each sequence's frames drawn by a moving-block bootstrap."""
        from ..blockboot import block_multiplicities

        w = np.empty(len(self.seq), dtype=np.float64)
        for s, (n, L) in enumerate(zip(self.n_frames, self.block)):
            m = block_multiplicities(int(n), int(L), 1, g)[0].astype(np.float64)
            rows = self.seq == s
            w[rows] = m[self.i[rows]] * m[self.j[rows]]
        return w


def frame_blocks(pairs: pd.DataFrame, frames_csvs: Sequence[str], block_s: float) -> FrameBlocks:
    """The FrameBlocks of calibration pairs, block lengths from each sequence's timestamps (frames.csv)."""
    names = list(dict.fromkeys(pairs["sequence"]))
    if len(names) != len(frames_csvs):
        raise SynthlocError(f"joint model: {len(frames_csvs)} frames.csv files for {len(names)} sequences")
    n_frames, block = [], []
    for name, f in zip(names, frames_csvs):
        t = descriptor_files.read_timestamps(f)
        if len(t) <= int(pairs.loc[pairs["sequence"] == name, "j"].max()):
            raise SynthlocError(f"{f}: {len(t)} frames, fewer than the overlap matrix of {name}")
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
        n_frames.append(len(t))
        block.append(max(1, int(round(block_s / dt))))
    code = pairs["sequence"].map({n: k for k, n in enumerate(names)}).to_numpy()
    return FrameBlocks(code, pairs["i"].to_numpy(), pairs["j"].to_numpy(), tuple(n_frames), tuple(block))


def block_seconds(gap_json: str | Path, block_s: float | None) -> float:
    """The bootstrap block length (s): eval.block_s, or the revisit gap chosen on calibration/validation data."""
    from ..contracts import revisit_gap

    return float(block_s) if block_s is not None else revisit_gap.gap_s(gap_json)


# -- bootstrap fits ---------------------------------------------------------------------------------------------
FIT_COLUMNS = [
    "model",
    "estimator",
    "b",
    "term",
    "coef",
    "se",
    "pvalue",
    "r2",
    "adj_r2",
    "r2_plain",
    "adj_r2_plain",
    "scale",
    "n",
    "converged",
]


def fit_bootstrap(
    formula: Formula,
    pairs: pd.DataFrame,
    idx: np.ndarray,
    estimators: Sequence[str] = ESTIMATORS,
    settings: MMSettings = MMSettings(),
) -> pd.DataFrame:
    """Fit `formula` by each estimator on every bootstrap sample (rows of `idx`), all samples at once.

    Returns one row per (estimator, sample, term): model, estimator, b, term, coef, se, pvalue, r2, adj_r2,
    r2_plain, adj_r2_plain, scale, n, converged. A sample on which a fit fails (singular design, zero S-scale)
    gives NaN rows, logged.
    """
    X_all = formula.design(pairs["D"].to_numpy(), pairs["I"].to_numpy())
    y_all = pairs["O"].to_numpy(dtype=np.float64)
    X, y = X_all[idx], y_all[idx]  # (B, n, p), (B, n)
    B, n, k = X.shape
    frames = []
    for est in estimators:
        f = _fit_samples(est, y, X, settings, formula.text)
        r2p, adj_p = plain_r2_batch(y, X, f.params)
        cols = {
            "model": formula.text,
            "estimator": est,
            "b": np.repeat(np.arange(B), k),
            "term": np.tile(formula.names, B),
            "coef": f.params.ravel(),
            "se": f.bse.ravel(),
            "pvalue": f.pvalues.ravel(),
        }
        per_fit = {"r2": f.r2, "adj_r2": f.adj_r2, "r2_plain": r2p, "adj_r2_plain": adj_p, "scale": f.scale}
        cols.update({c: np.repeat(v, k) for c, v in per_fit.items()})
        cols.update(n=n, converged=np.repeat(np.asarray(f.converged, dtype=bool), k))
        frames.append(pd.DataFrame(cols, columns=FIT_COLUMNS))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=FIT_COLUMNS)


def _fit_samples(est: str, y: np.ndarray, X: np.ndarray, settings: MMSettings, text: str) -> FitBatch:
    """One estimator on every sample (`fit_mm_batch` / `fit_ols_batch`). Should the batch fail (a singular
    matrix in the starts), each sample is fitted alone, so that only the failing ones get NaN."""
    fit = {"OLS": fit_ols_batch, "MM": lambda y, X: fit_mm_batch(y, X, settings)}[est]
    try:
        f = fit(y, X)
    except (np.linalg.LinAlgError, ValueError, ZeroDivisionError):
        parts = []
        for b in range(len(y)):
            try:
                parts.append(fit(y[b : b + 1], X[b : b + 1]))
            except (np.linalg.LinAlgError, ValueError, ZeroDivisionError) as e:
                parts.append(FitBatch.failed(1, X.shape[2], str(e)))
        f = FitBatch.concat(parts)
    for b in np.flatnonzero([bool(e) for e in f.error]):
        log.warning("model %s, %s, bootstrap %d: fit failed (%s)", text, est, b, f.error[b])
    return f


def plain_r2(y: np.ndarray, X: np.ndarray, params: np.ndarray) -> tuple[float, float]:
    """The ordinary R^2 = 1 - RSS / TSS of any fit's coefficients on its sample, and adjusted by (n - 1) / (n - p):
    the one definition both estimators can be compared on (MM's own R^2_w weights outliers down)."""
    r2, adj = plain_r2_batch(np.asarray(y)[None], np.asarray(X)[None], np.asarray(params)[None])
    return float(r2[0]), float(adj[0])


def plain_r2_batch(y: np.ndarray, X: np.ndarray, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`plain_r2` of B samples y (B, n), X (B, n, p), params (B, p); NaN where params are not finite or TSS is 0."""
    r = y - np.einsum("bnp,bp->bn", X, np.nan_to_num(params))
    tss = ((y - y.mean(1, keepdims=True)) ** 2).sum(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        r2 = np.where(tss > 0, 1.0 - (r * r).sum(1) / tss, np.nan)
    r2[~np.isfinite(params).all(1)] = np.nan
    n, p = X.shape[1:]
    return r2, 1.0 - (1.0 - r2) * (n - 1) / max(1, n - p)


# -- summaries ---------------------------------------------------------------------------------------------------
def summarise_coefficients(fits: pd.DataFrame, alpha: float = 0.05, ci: float = 0.95) -> pd.DataFrame:
    """Per model, estimator and term: mean, sd and percentile CI of the bootstrap coefficients, and significance.

    `share_p_below_alpha` is the share of bootstrap fits whose own test gives p < alpha; `significant` is true
    when the bootstrap percentile interval excludes 0 (the test we report as significance).
    """
    lo, hi = (1 - ci) / 2, 1 - (1 - ci) / 2
    g = fits.dropna(subset=["coef"]).groupby(["model", "estimator", "term"], sort=False)
    out = g.agg(
        mean=("coef", "mean"),
        sd=("coef", "std"),
        ci_low=("coef", lambda s: s.quantile(lo)),
        ci_high=("coef", lambda s: s.quantile(hi)),
        median_p=("pvalue", "median"),
        share_p_below_alpha=("pvalue", lambda s: float((s < alpha).mean())),
        n_fits=("coef", "size"),
    )
    out = out.reset_index()
    out["significant"] = (out["ci_low"] > 0) | (out["ci_high"] < 0)
    out["ci"] = ci
    out["alpha"] = alpha
    return out


def compare_models(fits: pd.DataFrame, settings: MMSettings = MMSettings()) -> pd.DataFrame:
    """Mean adjusted R^2 per model and estimator, next to the paper's value where it gives one."""
    per_fit = fits.drop_duplicates(["model", "estimator", "b"])
    g = per_fit.groupby(["model", "estimator"], sort=False)
    out = g.agg(
        adj_r2_mean=("adj_r2", "mean"),
        adj_r2_sd=("adj_r2", "std"),
        r2_mean=("r2", "mean"),
        plain_r2_mean=("r2_plain", "mean"),
        plain_adj_r2_mean=("adj_r2_plain", "mean"),
        n_fits=("adj_r2", lambda s: int(s.notna().sum())),
        n_failed=("adj_r2", lambda s: int(s.isna().sum())),
        n_not_converged=("converged", lambda s: int((~s.astype(bool)).sum())),
        pairs_per_fit=("n", "max"),
    ).reset_index()
    out["r2_kind"] = np.where(out["estimator"] == "MM", "robust R2_w (Renaud & Victoria-Feser 2010, lmrob)", "OLS R2")
    out["paper_adj_r2"] = [PAPER_ADJ_R2.get((m, e), np.nan) for m, e in zip(out["model"], out["estimator"])]
    out["estimator_settings"] = np.where(out["estimator"] == "MM", settings.short(), "ordinary least squares")
    order = {m: k for k, m in enumerate(("D", "I", "I + D:I", "D + I", "D + I + D:I"))}
    out["_o"] = [order.get(m, 99) for m in out["model"]]
    out["_e"] = [ESTIMATORS.index(e) if e in ESTIMATORS else 9 for e in out["estimator"]]
    return out.sort_values(["_o", "model", "_e"]).drop(columns=["_o", "_e"]).reset_index(drop=True)


def mean_models(coefs: pd.DataFrame, eval_models: Sequence[str]) -> dict:
    """{model text: {terms, slug, OLS: {term: mean}, MM: {term: mean}}} for the models evaluation uses."""
    out = {}
    for text in eval_models:
        f = parse_formula(text, "joint.eval_models")
        entry: dict = {"slug": f.slug, "terms": list(f.names)}
        for est in ESTIMATORS:
            sub = coefs[(coefs["model"] == f.text) & (coefs["estimator"] == est)].set_index("term")
            if sub.empty:
                continue
            missing = [t for t in f.names if t not in sub.index]
            if missing:
                raise SynthlocError(f"joint model {f.text} ({est}): no bootstrap fit succeeded for {missing}")
            entry[est] = {t: float(sub.loc[t, "mean"]) for t in f.names}
        out[f.text] = entry
    return out


def predict(model: dict, estimator: str, D: np.ndarray, I: np.ndarray) -> np.ndarray:
    """Predicted overlap (same shape as D) from a `mean_models` entry and an estimator ('OLS' or 'MM')."""
    terms = [t for t in model["terms"] if t != "Intercept"]
    beta = np.array([model[estimator][t] for t in model["terms"]])
    X = Formula(tuple(terms)).design(D, I)
    return (X @ beta).reshape(np.shape(D))


# -- entry points (used by the workflow scripts) -------------------------------------------------------------------
def fit_model_job(
    formula_text: str,
    depth: Sequence[str],
    intensity: Sequence[str],
    overlap: Sequence[str],
    names: Sequence[str],
    out_csv: str,
    *,
    n_bootstrap: int,
    bootstrap_pairs: int,
    positive_overlap: float,
    seed: int,
    efficiency: float,
    breakdown_point: float,
    frames: Sequence[str] | None = None,
    block_s: float | None = None,
) -> pd.DataFrame:
    """Rule fit_joint_model: all bootstrap fits (OLS and MM) of one model, written as a long CSV.

    frames / block_s: the calibration sequences' frames.csv and the block length (s) of the moving-block
    bootstrap over frames (None: pairs are drawn as if independent)."""
    formula = parse_formula(formula_text)
    pairs = calibration_pairs(depth, intensity, overlap, names)
    fb = frame_blocks(pairs, frames, block_s) if frames is not None and block_s is not None else None
    idx = bootstrap_indices(pairs["O"].to_numpy(), n_bootstrap, bootstrap_pairs, positive_overlap, seed, fb)
    log.info(
        "model O ~ %s: %d bootstrap samples of %d pairs from %d calibration pairs (%d overlapping)",
        formula.text,
        n_bootstrap,
        bootstrap_pairs,
        len(pairs),
        int((pairs["O"] >= positive_overlap).sum()),
    )
    fits = fit_bootstrap(formula, pairs, idx, settings=MMSettings(efficiency, breakdown_point))
    with atomic_write(out_csv, "w") as fh:
        fits.to_csv(fh, index=False)
    return fits


def intensity_method(stem: str, key: str = "joint.intensity") -> str:
    """The evaluation method ("Intensity", "Intensity-ImageNet") of the I term's descriptor file stem."""
    if stem not in INTENSITY_METHODS:
        known = ", ".join(INTENSITY_METHODS)
        raise SynthlocError(f"config key {key}: {stem!r} is not an intensity descriptor ({known})")
    return INTENSITY_METHODS[stem]


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule fit_joint_model: one model `formula` fitted on the calibration sequences' pairs (`depth`,
    `intensity`, `overlap`, `frames` in the order of `sequences`) by balanced block-bootstrap, into `fits`."""
    fit_model_job(
        conf["formula"],
        inputs.depth,
        inputs.intensity,
        inputs.overlap,
        conf["sequences"],
        outputs.fits,
        frames=list(inputs.frames),
        **bootstrap_settings(conf, inputs.gap),
    )


def bootstrap_settings(conf, gap_json) -> dict:
    """The bootstrap and MM keyword arguments the three joint rules share, from a rule's conf (the `joint` keys
    its params pass) and the revisit gap file (the block length when joint.block_s is null)."""
    return {
        "n_bootstrap": int(conf["n_bootstrap"]),
        "bootstrap_pairs": int(conf["bootstrap_pairs"]),
        "positive_overlap": float(conf["positive_overlap"]),
        "seed": int(conf["seed"]),
        "efficiency": float(conf["efficiency"]),
        "breakdown_point": float(conf["breakdown_point"]),
        "block_s": block_seconds(gap_json, conf["block_s"]),
    }
