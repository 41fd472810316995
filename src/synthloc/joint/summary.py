"""Rule summarise_joint: the calibrated model from the per-model bootstrap fits (`joint`) and what `per_sequence`
measures of it on the calibration pairs (its own R^2, where it rises with a distance, the monotone choice).

Kept apart from `joint` so that the fits never import `per_sequence` (which scores them elsewhere)."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ..contracts import joint_models
from ..utils import SynthlocError, atomic_write
from . import (
    bootstrap_indices,
    bootstrap_settings,
    calibration_pairs,
    compare_models,
    frame_blocks,
    intensity_method,
    mean_models,
    parse_formula,
    per_sequence,
    summarise_coefficients,
)
from .robust import MMSettings

log = logging.getLogger("synthloc.joint")


def summarise_job(
    fit_csvs: Sequence[str],
    coefficients_csv: str,
    comparison_csv: str,
    models_json: str,
    *,
    eval_models: Sequence[str],
    intensity: str,
    alpha: float,
    ci: float,
    efficiency: float,
    breakdown_point: float,
    n_bootstrap: int,
    bootstrap_pairs: int,
    positive_overlap: float,
    seed: int,
    calibration: Sequence[str],
    pair_files: tuple[Sequence[str], Sequence[str], Sequence[str]] | None = None,
    frames: Sequence[str] | None = None,
    block_s: float | None = None,
    slopes_csv: str | None = None,
    monotone: str = "off",
    monotone_tolerance: float = 0.0,
) -> None:
    """Rule summarise_joint: coefficients.csv, model_comparison.csv and models.json from the per-model fits.

    `intensity` is the I term's descriptor file stem (joint.intensity: intensity or intensity_imagenet): models.json
    records it, and each model entry the evaluation method it is (`intensity`: "Intensity-ImageNet"), so the
    evaluation scores a joint model with the distances it was fitted on.

    With the calibration sequences' (depth, intensity, overlap) files `pair_files` (and `frames` / `block_s` as
    the fits had them): the calibrated (bootstrap-mean) coefficients' own R^2 on the calibration fit's bootstrap
    samples (model_comparison.csv cal_r2_w, cal_r2_plain: the in-sample value of the out-of-sample R^2 that
    the per-sequence job reports), slopes.csv, where each model's calibrated prediction rises with D or I over
    the pooled calibration pairs (`per_sequence.slope_table`), and with `monotone` "drop_terms" the evaluation
    models replaced by monotone nested ones (`per_sequence.monotone_choice`), recorded in models.json."""
    tables = []
    for p in fit_csvs:
        try:
            tables.append(pd.read_csv(p))
        except (OSError, pd.errors.ParserError) as e:
            raise SynthlocError(f"{p}: cannot read bootstrap fits ({e})") from None
    fits = pd.concat(tables, ignore_index=True)
    settings = MMSettings(efficiency, breakdown_point)
    coefs = summarise_coefficients(fits, alpha, ci)
    comparison = compare_models(fits, settings)
    i_method = intensity_method(intensity)
    models = {text: m | {"intensity": i_method} for text, m in mean_models(coefs, eval_models).items()}
    slope_rows, mono = [], {"mode": monotone, "tolerance": monotone_tolerance}
    if pair_files is not None:
        wrong = [f for f in pair_files[1] if Path(f).name != f"{intensity}.npy"]
        if wrong:  # models.json would name one intensity and the coefficients be fitted on another
            raise SynthlocError(
                f"joint model: joint.intensity is {intensity} but the I term's calibration files are {wrong[0]} "
                f"(expected {intensity}.npy)"
            )
        pairs = calibration_pairs(*pair_files, calibration)
        D, I = pairs["D"].to_numpy(), pairs["I"].to_numpy()
        formulas = {f.slug: f for f in (parse_formula(m) for m in dict.fromkeys(fits["model"]))}
        fb = frame_blocks(pairs, frames, block_s) if frames is not None and block_s is not None else None
        idx = bootstrap_indices(pairs["O"].to_numpy(), n_bootstrap, bootstrap_pairs, positive_overlap, seed, fb)
        cal = per_sequence.calibrated_r2_table(coefs, list(formulas.values()), pairs, idx, settings)
        comparison = comparison.merge(cal[["model", "estimator", "cal_r2_w", "cal_r2_plain"]], how="left")
        slope_tab = per_sequence.slope_table(coefs, list(formulas.values()), D, I)
        slope_rows = slope_tab.to_dict("records")
        if slopes_csv:
            with atomic_write(slopes_csv, "w") as fh:
                slope_tab.to_csv(fh, index=False, float_format="%.6g")
        if monotone == "drop_terms":
            choice = per_sequence.monotone_choice(coefs, formulas, eval_models, D, I, monotone_tolerance)
            models = per_sequence.apply_monotone(models, coefs, choice)
    elif monotone != "off":
        raise SynthlocError("joint.monotone: needs the calibration pairs (pair_files) to test the slopes")
    with atomic_write(coefficients_csv, "w") as fh:
        coefs.to_csv(fh, index=False, float_format="%.6g")
    with atomic_write(comparison_csv, "w") as fh:
        comparison.to_csv(fh, index=False, float_format="%.6g")
    doc = {
        "response": "O",
        "intensity": {"file": f"{intensity}.npy", "method": i_method},
        "calibration": list(calibration),
        "n_bootstrap": n_bootstrap,
        "bootstrap_pairs": bootstrap_pairs,
        "balance_overlap": positive_overlap,
        "seed": seed,
        "bootstrap_seed": "stable_seed(seed, 'joint', 'bootstrap', b)",
        "mm": settings.describe(),
        "ols": "ordinary least squares (statsmodels OLS)",
        "coefficients": "bootstrap means",
        "monotone": mono,
        "slopes": slope_rows,
        "models": models,
    }
    joint_models.write(models_json, doc)
    for _, r in comparison.iterrows():
        log.info(
            "O ~ %-12s %-3s adjusted R^2 %.3f (paper %s)",
            r["model"],
            r["estimator"],
            r["adj_r2_mean"],
            "-" if np.isnan(r["paper_adj_r2"]) else f"{r['paper_adj_r2']:.2f}",
        )


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule summarise_joint: the calibrated models from the per-model fits `fits` (coefficients, comparison,
    models.json through `contracts.joint_models`, slopes)."""
    summarise_job(
        inputs.fits,
        outputs.coefficients,
        outputs.comparison,
        outputs.models,
        eval_models=list(conf["eval_models"]),
        intensity=str(conf["intensity"]),
        alpha=float(conf["alpha"]),
        ci=float(conf["ci"]),
        calibration=list(conf["sequences"]),
        pair_files=(list(inputs.depth), list(inputs.intensity), list(inputs.overlap)),
        frames=list(inputs.frames),
        **bootstrap_settings(conf, inputs.gap),
        slopes_csv=outputs.slopes,
        monotone=str(conf["monotone"]),
        monotone_tolerance=float(conf["monotone_tolerance"]),
    )
