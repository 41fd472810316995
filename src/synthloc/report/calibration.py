"""Report: how the calibrated joint model transfers (section 3's calibration paragraphs and tables).

Reads what `joint.summary.summarise_job` and `joint.per_sequence.per_sequence_job` wrote: the calibrated
coefficients' in-sample R^2 (model_comparison.csv cal_r2_w / cal_r2_plain), where their prediction rises with a
distance (models.json "slopes", joint/slopes.csv), the joint.monotone replacements (models.json), and per evaluated
sequence the calibrated coefficients' out-of-sample R^2 beside the sequence's own refit (joint/per_sequence/*.csv).
"""

from __future__ import annotations

import pandas as pd

from .common import Doc, fmt, md_table


def calibration_sentence(meta: dict) -> str:
    """Which sequences the model was calibrated on, and how their pairs were pooled."""
    cal = meta.get("calibration", [])
    if len(cal) > 1:
        return (
            f"Calibrated on the pooled pairs of {len(cal)} sequences ({', '.join(cal)}): each bootstrap sample "
            f"draws every sequence's frames by its own moving-block bootstrap (no block spans two sequences), then "
            f"pairs from all of them. "
        )
    return f"Calibrated on {', '.join(cal) or 'the calibration sequence'}. "


def slopes_and_monotone(doc: Doc, meta: dict, comp: pd.DataFrame) -> None:
    """The calibrated coefficients' in-sample R^2, where their prediction rises with D or I, and what
    joint.monotone replaced."""
    if {"cal_r2_w", "cal_r2_plain"} <= set(comp.columns):
        t = comp[["model", "estimator", "r2_mean", "cal_r2_w", "plain_r2_mean", "cal_r2_plain"]].copy()
        t.columns = ["model", "estimator", "R^2 (fits)", "R^2_w (mean coef.)", "plain R^2 (fits)", "plain (mean)"]
        doc.add(
            "",
            "The calibrated model is the fits' mean coefficients; its own R^2 on the same bootstrap samples "
            "(robust R^2_w, and plain), beside the fits' mean unadjusted R^2 (R^2_w for MM, R^2 for OLS) - the "
            "in-sample values of the out-of-sample R^2 in the per-sequence table below:",
            "",
        )
        doc.add(*md_table(t))
    slopes = pd.DataFrame(meta.get("slopes") or [])
    if not slopes.empty:
        s = slopes.copy()
        s["slope range"] = [f"[{fmt(a)}, {fmt(b)}]" for a, b in zip(s["slope_min"], s["slope_max"])]
        s = s[["model", "estimator", "distance", "slope range", "share_rising"]]
        s.columns = ["model", "estimator", "distance", "dO/d(distance) over the pairs", "share of pairs rising"]
        doc.add(
            "",
            "Where predicted overlap rises with a descriptor distance, over the calibration pairs "
            "(dO/dD = b_D + b_DI I and dO/dI = b_I + b_DI D at each pair's other distance; `joint/slopes.csv`). "
            "A rising model ranks pairs the wrong way round there:",
            "",
        )
        doc.add(*md_table(s))
    mono = meta.get("monotone") or {}
    if mono.get("mode", "off") == "off":
        return
    lines = []
    for text, m in (meta.get("models") or {}).items():
        for est, ch in (m.get("monotone") or {}).items():
            share = ", ".join(f"{d} {v:.1%}" for d, v in ch.get("share_rising", {}).items())
            if ch.get("dropped"):
                kept, dropped = " + ".join(ch["terms"]), ", ".join(ch["dropped"])
                lines.append(f"- O ~ {text} ({est}): scored as O ~ {kept}, {dropped} dropped (rising: {share or '-'}).")
            elif ch.get("note"):
                lines.append(f"- O ~ {text} ({est}): {ch['note']} (rising share {share}).")
    doc.add(
        "",
        f"`joint.monotone: {mono['mode']}` (tolerance {mono.get('tolerance', 0):.1%} of the calibration pairs): an "
        f"evaluation model whose prediction rises with D or I on more of them is scored with its largest nested "
        f"model that does not (model selection, each nested model fitted by the same estimator on the same "
        f"samples; the dropped terms score 0). " + ("Replaced:" if lines else "No evaluation model needed it."),
    )
    if lines:
        doc.add("", *lines)


def transfer_table(doc: Doc, ps: pd.DataFrame, models) -> None:
    """Per evaluated sequence: the calibrated coefficients' out-of-sample R^2 beside the sequence's own refit."""
    if "cal_r2_w" not in ps.columns:
        return
    ok = ps[ps["n_fits"] > 0]
    models = [m for m in models if m in set(ok["model"])]
    if ok.empty or not models:
        return
    t = ok.drop_duplicates("sequence")[["sequence", "role"]].set_index("sequence")

    def pair(r, a, b):
        return [f"{fmt(x, 2)} / {fmt(y, 2)}" for x, y in zip(r[a], r[b])]

    for m in models:
        for est in ("MM", "OLS"):
            r = ok[(ok["model"] == m) & (ok["estimator"] == est)].set_index("sequence").reindex(t.index)
            if r["n_fits"].isna().all():
                continue
            if est == "MM":
                t[f"{m} MM R^2_w"] = pair(r, "r2_mean", "cal_r2_w")
            t[f"{m} {est} plain R^2"] = pair(r, "plain_r2_mean", "cal_r2_plain")
            if est == "MM":
                rising = r.reindex(columns=["cal_rising_D", "cal_rising_I"]).max(axis=1)
                t[f"{m} MM rising"] = [fmt(v, 2) for v in rising]
    doc.add(
        "",
        "How the calibrated coefficients transfer. On each sequence's own refit samples: the refit's R^2 / the "
        "calibrated coefficients' R^2 (out of sample; in sample on a calibration sequence), robust R^2_w for MM "
        "and plain R^2 for both; 'rising' is the share of the sequence's pairs on which the calibrated MM "
        "prediction rises with D or I (the larger of the two):",
        "",
    )
    doc.add(*md_table(t.reset_index()))
