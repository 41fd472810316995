"""A study's Markdown tables (`synthloc.study`): the runs with their validation AUC and wall time, the paired
differences against the reference, and the effect-against-noise judgement of each variant."""

from __future__ import annotations

import numpy as np
import pandas as pd

MARKS = (
    "`*`: the interval excludes 0 by more than two Monte Carlo errors of its bound (decided, the evaluation's rule); "
    "`(*)`: it excludes 0 by less (too close to call)."
)


def mark(excludes_zero: bool, decided: bool) -> str:
    """` *` for a decided difference, ` (*)` for one whose interval excludes 0 within Monte Carlo error."""
    return " *" if decided else (" (*)" if excludes_zero else "")


def judged(diffs: pd.DataFrame, runs: pd.DataFrame, effect: str, noise: str) -> tuple[pd.DataFrame, dict]:
    """An effect's differences beside a spread's, comparison by comparison: e.g. |bf16 - fp32| (the `fp32`
    variant against the bf16 reference) beside |fp32 seed 7 - fp32 seed 2016| (`fp32_seed` against `fp32`), on the
    same sequences, methods and metrics. Returns the rows and a summary: how many comparisons the effect exceeds
    the spread on, the median |difference| of each, and the same for the depth net's final validation AUC."""
    cols = ["key", "role", "method", "metric"]
    e = diffs[diffs["variant"] == effect].set_index(cols)["diff"].rename("effect")
    n = diffs[diffs["variant"] == noise].set_index(cols)["diff"].rename("noise")
    rows = pd.concat([e, n], axis=1, join="inner").reset_index()
    rows["effect_larger"] = rows["effect"].abs() > rows["noise"].abs() + 1e-12
    r = runs.set_index("variant")

    def auc_step(v: str) -> float:
        return float(r.loc[v, "val_auc_final"] - r.loc[r.loc[v, "compared_with"], "val_auc_final"])

    summary = {
        "effect": effect,
        "noise": noise,
        "comparisons": int(len(rows)),
        "effect_larger": int(rows["effect_larger"].sum()),
        "median_abs_effect": float(rows["effect"].abs().median()) if len(rows) else float("nan"),
        "median_abs_noise": float(rows["noise"].abs().median()) if len(rows) else float("nan"),
        "val_auc_effect": auc_step(effect) if effect in r.index and noise in r.index else float("nan"),
        "val_auc_noise": auc_step(noise) if effect in r.index and noise in r.index else float("nan"),
    }
    return rows, summary


def markdown(study, diffs: pd.DataFrame, runs: pd.DataFrame, command: str, vals: pd.DataFrame | None = None) -> str:
    """The study's (`study.Study`) tables as Markdown: the runs (validation AUC, wall time), then the paired
    differences."""
    lines = [
        f"# Study: {study.path.name}",
        "",
        f"Command: `{command}`. Reference: `{study.reference}`. Intervals: {int(100 * 0.95)} % moving-block "
        "bootstrap over frames (the evaluation's seed and blocks), paired: both variants on the same replicates. "
        "Revisit protocol (pairs farther apart than the revisit gap of the reference run). Wall: the variant's own "
        "run, which started from a copy of the reference's folder (only what it changes reran); job time: the sum "
        "over every job of the variant's config (benchmarks/), what the whole config costs one job at a time.",
        "",
        "## Runs (validation data)",
        "",
        "| variant | what it changes | compared with | val AUC init | val AUC final | val AUC best | wall (s) "
        "| job time of the whole config (s) | commit | date |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in runs.itertuples():
        lines.append(
            f"| {r.variant} | {r.description} | {r.compared_with or '-'} | {r.val_auc_init:.3f} | "
            f"{r.val_auc_final:.3f} | {r.val_auc_best:.3f} | {r.wall_s:.0f} | {r.job_s:.0f} | {r.commit} | {r.date} |"
        )
    if vals is not None and not vals.empty:
        lines += [
            "",
            "## Validation ROC-AUC with intervals",
            "",
            "Both nets of each run (trained: model.pt; untrained: init.pt, its seeded initialisation) on the run's "
            "own validation pairs, embedded in fp32; 95 % moving-block bootstrap over the trajectory's frames "
            "(the evaluation's seed and blocks). A difference is paired (same replicates) where both runs drew the "
            "same validation pairs from the same frames; otherwise it is left out. " + MARKS,
            "",
            "| variant | minus | trajectory | net | pairs | AUC [interval] | trained - untrained | that run "
            "| diff [interval] |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in vals.itertuples():
            auc = f"{r.variant_auc:.3f} [{r.variant_low:.3f}, {r.variant_high:.3f}]"
            base = f"{r.base_auc:.3f}" if np.isfinite(r.base_auc) else "-"
            if r.paired:
                diff = f"{r.diff:+.3f} [{r.low:+.3f}, {r.high:+.3f}]" + mark(r.excludes_zero, r.decided)
            else:
                diff = "(other validation pairs or frames)" if r.compared_with else "-"
            gain = "-"
            if np.isfinite(r.trained_minus_untrained):
                tmu_out = bool(r.tmu_low > 0 or r.tmu_high < 0)
                gain = f"{r.trained_minus_untrained:+.3f} [{r.tmu_low:+.4f}, {r.tmu_high:+.4f}]" + mark(
                    tmu_out, r.tmu_decided
                )
            lines.append(
                f"| {r.variant} | {r.compared_with or '-'} | {r.trajectory} | {r.state} | {r.pairs} | {auc} | "
                f"{gain} | {base} | {diff} |"
            )
    if not diffs.empty:
        lines += ["", "## Paired differences, variant minus the run it is compared with", ""]
        lines += [
            "| variant | minus | sequence (role) | method | metric | that run | variant | diff [interval] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in diffs.itertuples():
            ci = f"[{r.low:+.3f}, {r.high:+.3f}]" if np.isfinite(r.low) else f"(no interval: {r.interval_note})"
            lines.append(
                f"| {r.variant} | {r.compared_with} | {r.key} ({r.role}) | {r.method} | {r.metric} | "
                f"{r.reference:.3f} | {r.variant_value:.3f} | {r.diff:+.3f} {ci}{mark(r.excludes_zero, r.decided)} |"
            )
        lines += ["", MARKS]
        for j in study.judge:
            if not {j["effect"], j["noise"]} <= set(diffs["variant"]):
                continue
            rows, sm = judged(diffs, runs, j["effect"], j["noise"])
            lines += [
                "",
                f"## Is `{j['effect']}` larger than the spread `{j['noise']}` measures?",
                "",
                f"Comparison by comparison (sequence x method x metric), |{j['effect']} minus "
                f"{study.base_of(j['effect'])}| against |{j['noise']} minus {study.base_of(j['noise'])}|: the effect "
                f"is larger on **{sm['effect_larger']} of {sm['comparisons']}**; median |difference| "
                f"{sm['median_abs_effect']:.3f} against {sm['median_abs_noise']:.3f}. Depth net's final validation "
                f"AUC: {sm['val_auc_effect']:+.3f} against {sm['val_auc_noise']:+.3f}. One pair of seeds is one "
                "draw of the spread, not its distribution.",
                "",
                "| sequence (role) | method | metric | effect | spread | effect larger |",
                "|---|---|---|---|---|---|",
            ]
            for r in rows.itertuples():
                lines.append(
                    f"| {r.key} ({r.role}) | {r.method} | {r.metric} | {r.effect:+.3f} | {r.noise:+.3f} | "
                    f"{'yes' if r.effect_larger else ''} |"
                )
    if study.notes is not None:
        lines += ["", study.notes.read_text().rstrip("\n")]
    return "\n".join(lines) + "\n"


# -- command line ------------------------------------------------------------------------------------------------
