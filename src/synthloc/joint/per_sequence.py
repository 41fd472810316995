"""How the joint model calibrated on the calibration sequences transfers to other sequences.

The calibrated model is the bootstrap-mean coefficients of O ~ f(D, I) fitted on the pooled pairs of every
calibration sequence (`joint.fit_model_job`; the block bootstrap draws each sequence's frames on its own, so no
block spans two sequences). Three questions about it, answered here and reported beside the per-sequence refits:

- How much of an evaluated sequence's overlap do the calibrated coefficients explain, out of sample? The robust
  R^2_w (the MM fit's measure) and the plain R^2 of the calibrated prediction on the same balanced bootstrap
  samples the per-sequence refit uses (`transfer_r2`). The refit's own R^2 is the in-sample ceiling; on a
  calibration sequence itself the calibrated R^2 is the in-sample R^2 of the calibrated coefficients.
- Where does predicted overlap rise with a descriptor distance? dO/dD = b_D + b_DI I and dO/dI = b_I + b_DI D
  at every pair's other distance: the share of pairs where the slope is positive (`slope_table`). A model whose
  overlap rises as descriptors grow apart inverts the ranking it is used for on those pairs.
- `joint.monotone: drop_terms` replaces an evaluation model that rises on more than `joint.monotone_tolerance`
  of the calibration pairs by its largest nested model (fitted by the same estimator on the same bootstrap
  samples) that does not: first without the interaction D:I, then also without any main effect whose
  coefficient is positive (`monotone_choice`). The replacement keeps the model's name and terms, the dropped
  terms' coefficients 0, and says which terms it dropped; this is model selection on the calibration pairs, not
  a constrained fit.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
import pandas as pd

from .. import joint
from ..contracts.joint_models import ESTIMATORS
from ..utils import SynthlocError, atomic_write
from .robust import MMSettings, _tukey_weights, _tuning, lmrob_correction, mscale, robust_r2_batch

log = logging.getLogger("synthloc.joint.per_sequence")

MONOTONE = ("off", "drop_terms")


def mean_coefficients(coefs: pd.DataFrame, model: str, estimator: str, names: Sequence[str]) -> np.ndarray | None:
    """The bootstrap-mean coefficients of one model and estimator from coefficients.csv, in `names` order
    (None when the table lacks any of them)."""
    sub = coefs[(coefs["model"] == model) & (coefs["estimator"] == estimator)].set_index("term")["mean"]
    if any(t not in sub.index for t in names):
        return None
    return sub.loc[list(names)].to_numpy(dtype=np.float64)


def transfer_r2(
    beta: np.ndarray, y: np.ndarray, X: np.ndarray, settings: MMSettings = MMSettings()
) -> tuple[np.ndarray, np.ndarray]:
    """(robust R^2_w, plain R^2), each (B,), of fixed coefficients beta (p,) on samples y (B, n), X (B, n, p).

    R^2_w as `robust.robust_r2` (R's summary.lmrob) with robustness weights psi(r/s)/(r/s) of the 95 % efficient
    bisquare, s the M-scale of the residuals with the S-step's bisquare (the scale the MM fit would start from);
    unadjusted, since nothing was fitted on these samples."""
    c_s, b, c = _tuning(settings.breakdown_point, settings.efficiency)
    fitted = np.einsum("bnp,p->bn", X, beta)
    r = y - fitted
    s = mscale(r, c_s, b, X.shape[2])
    with np.errstate(invalid="ignore", divide="ignore"):
        w = _tukey_weights(r / s[:, None], c)
        r2w = robust_r2_batch(y, fitted, w, lmrob_correction(c), X.shape[2])[0]
        tss = ((y - y.mean(1, keepdims=True)) ** 2).sum(1)
        r2 = 1.0 - (r * r).sum(1) / tss
    return np.where(s > 0, r2w, np.nan), r2


def calibrated_r2_table(
    coefs: pd.DataFrame, formulas: Sequence, pairs: pd.DataFrame, idx: np.ndarray, settings: MMSettings
) -> pd.DataFrame:
    """Per model and estimator of `coefs`: the mean over the bootstrap samples `idx` (rows into `pairs`) of the
    calibrated coefficients' robust and plain R^2 (`transfer_r2`), and over all `pairs` the share on which their
    prediction rises with D or I: columns model, estimator, cal_r2_w, cal_r2_plain, cal_rising_D, cal_rising_I."""
    D, I = pairs["D"].to_numpy(), pairs["I"].to_numpy()
    y = pairs["O"].to_numpy(dtype=np.float64)
    rows = []
    for f in formulas:
        X = f.design(D, I)
        for est in dict.fromkeys(coefs["estimator"]):
            beta = mean_coefficients(coefs, f.text, est, f.names)
            if beta is None:
                continue
            r2w, r2p = transfer_r2(beta, y[idx], X[idx], settings)
            row = {"model": f.text, "estimator": est, "cal_r2_w": np.nanmean(r2w), "cal_r2_plain": np.nanmean(r2p)}
            for dist, sl in slopes(f.terms, beta, D, I).items():
                row[f"cal_rising_{dist}"] = float((sl > 0).mean())
            rows.append(row)
    cols = ["model", "estimator", "cal_r2_w", "cal_r2_plain", "cal_rising_D", "cal_rising_I"]
    return pd.DataFrame(rows).reindex(columns=cols)


def slopes(terms: Sequence[str], beta: np.ndarray, D: np.ndarray, I: np.ndarray) -> dict[str, np.ndarray]:
    """dO/dD and dO/dI of the model 1 + terms with coefficients beta (intercept first) at each pair (D, I):
    {'D': b_D + b_DI I, 'I': b_I + b_DI D}, only for the distances the model uses."""
    coef = dict(zip(("Intercept", *terms), beta))
    bdi = coef.get("D:I", 0.0)
    out = {}
    if "D" in coef or "D:I" in coef:
        out["D"] = coef.get("D", 0.0) + bdi * np.asarray(I, dtype=np.float64)
    if "I" in coef or "D:I" in coef:
        out["I"] = coef.get("I", 0.0) + bdi * np.asarray(D, dtype=np.float64)
    return out


def slope_table(coefs: pd.DataFrame, formulas: Sequence, D: np.ndarray, I: np.ndarray) -> pd.DataFrame:
    """Per model, estimator and distance: the slope's min and max over the pairs (D, I) and the share of pairs
    where it is positive (predicted overlap rises with that distance)."""
    rows = []
    for f in formulas:
        for est in dict.fromkeys(coefs["estimator"]):
            beta = mean_coefficients(coefs, f.text, est, f.names)
            if beta is None:
                continue
            for dist, s in slopes(f.terms, beta, D, I).items():
                rows.append(
                    {
                        "model": f.text,
                        "estimator": est,
                        "distance": dist,
                        "slope_min": float(s.min()),
                        "slope_max": float(s.max()),
                        "share_rising": float((s > 0).mean()),
                        "n_pairs": len(s),
                    }
                )
    cols = ["model", "estimator", "distance", "slope_min", "slope_max", "share_rising", "n_pairs"]
    return pd.DataFrame(rows, columns=cols)


def monotone_choice(
    coefs: pd.DataFrame, formulas: dict, eval_models: Sequence[str], D: np.ndarray, I: np.ndarray, tolerance: float
) -> dict:
    """For each evaluation model and estimator whose calibrated prediction rises with D or I on more than
    `tolerance` of the pairs (D, I): the nested model it is replaced by, tried in order: without D:I; then also
    without each main effect whose coefficient in that model is positive. Returns {model: {estimator: {"terms":
    kept terms, "dropped": [...], "share_rising": {distance: share} of the kept model}}}; a model within the bound
    keeps all its terms, one without a monotone nested model too (with a "note")."""
    by_text = {f.text: f for f in formulas.values()}

    def fitted(terms, est, of):
        g = by_text.get(" + ".join(terms))
        if g is None:
            raise SynthlocError(
                f"config key joint.models: joint.monotone needs the nested model O ~ {' + '.join(terms)} of "
                f"O ~ {of} among the fitted models"
            )
        beta = mean_coefficients(coefs, g.text, est, g.names)
        share = {} if beta is None else {d: float((v > 0).mean()) for d, v in slopes(g.terms, beta, D, I).items()}
        return beta, share

    out: dict = {}
    for text in eval_models:
        f = joint.parse_formula(text, "joint.eval_models")
        for est in dict.fromkeys(coefs["estimator"]):
            beta, share = fitted(f.terms, est, f.text)
            if beta is None:
                continue
            choice = {"terms": list(f.terms), "dropped": [], "share_rising": share}
            if max(share.values(), default=0.0) > tolerance:
                choice["note"] = "no nested model is monotone: kept"
                terms = tuple(t for t in f.terms if t != "D:I")
                while terms:
                    b2, share2 = fitted(terms, est, f.text)
                    if b2 is None:
                        break
                    if max(share2.values(), default=0.0) <= tolerance:
                        choice = {"terms": list(terms), "dropped": [t for t in f.terms if t not in terms]}
                        choice["share_rising"] = share2
                        break
                    kept = tuple(t for t, v in zip(terms, b2[1:]) if v <= 0)
                    terms = kept if kept != terms else ()
            out.setdefault(f.text, {})[est] = choice
    return out


def monotone_candidates(terms: Sequence[str]) -> list[tuple[str, ...]]:
    """Every nested model `monotone_choice` may fall back to for a model 1 + terms: without D:I, and every
    non-empty subset of the main effects."""
    main = tuple(t for t in terms if t != "D:I")
    subsets = [tuple(t for k, t in enumerate(main) if mask >> k & 1) for mask in range(2 ** len(main) - 1, 0, -1)]
    return [s for s in subsets if s != tuple(terms)]


def check_monotone(jconf: dict, formulas: dict) -> None:
    """With joint.monotone drop_terms, every nested model an evaluation model may fall back to must be fitted
    (in joint.models); a one-line config error names the first missing one."""
    if jconf.get("monotone", "off") == "off":
        return
    have = {f.text for f in formulas.values()}
    for text in jconf["eval_models"]:
        f = joint.parse_formula(text, "joint.eval_models")
        for terms in monotone_candidates(f.terms):
            if " + ".join(terms) not in have:
                raise SynthlocError(
                    f"config key joint.models: joint.monotone drop_terms needs O ~ {' + '.join(terms)} (nested in "
                    f"the evaluation model O ~ {f.text}) among the fitted models"
                )


def apply_monotone(models: dict, coefs: pd.DataFrame, choice: dict) -> dict:
    """models.json's model entries with each replaced estimator's coefficients taken from its nested model (the
    dropped terms 0), and a `monotone` record of what was dropped."""
    for text, per_est in choice.items():
        entry = models.get(text)
        if entry is None:
            continue
        for est, ch in per_est.items():
            if not ch["dropped"] or est not in entry:
                continue
            kept = ("Intercept", *ch["terms"])
            beta = mean_coefficients(coefs, " + ".join(ch["terms"]), est, kept)
            entry[est] = {t: 0.0 for t in entry["terms"]} | dict(zip(kept, map(float, beta)))
        entry["monotone"] = per_est
    return models


# -- the per-sequence refits (rule fit_joint_per_sequence) -----------------------------------------------------
def per_sequence_job(
    key: str,
    role: str,
    depth: str,
    intensity: str,
    overlap: str,
    out_csv: str,
    *,
    models: Sequence[str],
    n_bootstrap: int,
    bootstrap_pairs: int,
    positive_overlap: float,
    seed: int,
    efficiency: float,
    breakdown_point: float,
    frames: str | None = None,
    block_s: float | None = None,
    coefficients: str | None = None,
) -> pd.DataFrame:
    """Rule fit_joint_per_sequence: the model comparison refitted on one evaluated sequence alone, and how the
    calibrated coefficients (`coefficients`: coefficients.csv of the calibration fit) do on it.

    A diagnostic, not used for scoring: the calibration fit summarises the calibration sequences, and how much
    depth and intensity explain of overlap varies from room to room. The same balanced bootstrap and estimators
    as the calibration fit, with `n_bootstrap` samples; on the same samples the calibrated coefficients'
    out-of-sample R^2 (`transfer_r2`: cal_r2_w, cal_r2_plain; the refit's r2_mean and plain_r2_mean are
    its in-sample counterparts), and over all the sequence's pairs the share where the calibrated prediction
    rises with D or I (cal_rising_D, cal_rising_I). A sequence without both overlapping and other pairs gets one
    row per model with n_fits 0 and the reason, so the table still names it.
    """
    formulas = list(joint.model_set(models, []).values())
    pairs = joint.calibration_pairs([depth], [intensity], [overlap], [key])
    O = pairs["O"].to_numpy()
    meta = {
        "sequence": key,
        "role": role,
        "n_pairs": len(pairs),
        "positive_rate": float((O >= positive_overlap).mean()) if len(O) else np.nan,
    }
    cal = read_coefficients(coefficients) if coefficients else None
    fb = joint.frame_blocks(pairs, [frames], block_s) if frames is not None and block_s is not None else None
    try:
        idx = joint.bootstrap_indices(O, n_bootstrap, bootstrap_pairs, positive_overlap, seed, fb)
    except SynthlocError as e:
        log.warning("%s: %s", key, e)
        out = pd.DataFrame(
            [
                {**meta, "model": f.text, "estimator": est, "n_fits": 0, "note": str(e)}
                for f in formulas
                for est in ESTIMATORS
            ]
        )
    else:
        settings = MMSettings(efficiency, breakdown_point)
        fits = pd.concat([joint.fit_bootstrap(f, pairs, idx, settings=settings) for f in formulas], ignore_index=True)
        comp = joint.compare_models(fits, settings)
        cols = ["model", "estimator", "adj_r2_mean", "adj_r2_sd", "r2_mean", "plain_r2_mean", "n_fits", "n_failed"]
        out = comp[cols + ["pairs_per_fit", "r2_kind", "paper_adj_r2"]].assign(**meta, note="")
        if cal is not None:
            extra = calibrated_r2_table(cal, formulas, pairs, idx, settings)
            out = out.merge(extra, on=["model", "estimator"], how="left")
        out = out[list(meta) + [c for c in out.columns if c not in meta]]
        for _, r in out.iterrows():
            log.info("%s O ~ %-12s %-3s adjusted R^2 %.3f", key, r["model"], r["estimator"], r["adj_r2_mean"])
    with atomic_write(out_csv, "w") as fh:
        out.to_csv(fh, index=False, float_format="%.6g")
    return out


def read_coefficients(path: str) -> pd.DataFrame:
    """coefficients.csv of the calibration fit, checked readable."""
    try:
        return pd.read_csv(path)
    except (OSError, pd.errors.ParserError) as e:
        raise SynthlocError(f"{path}: cannot read the calibrated coefficients ({e})") from None


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule fit_joint_per_sequence: the joint models refitted on the sequence `conf["dataset"]/conf["sequence"]`
    beside the calibrated coefficients (`coefficients`, when there are some), into `table`."""
    per_sequence_job(
        f"{conf['dataset']}/{conf['sequence']}",
        conf["role"],
        inputs.depth,
        inputs.intensity,
        inputs.overlap,
        outputs.table,
        models=list(conf["models"]),
        frames=inputs.frames,
        **joint.bootstrap_settings(conf, inputs.gap),
        coefficients=inputs.coefficients[0] if inputs.coefficients else None,
    )
