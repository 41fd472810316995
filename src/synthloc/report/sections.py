"""Report sections 1-3: what the stages measured, one function per section.

1 data sets and roles, 2 Siamese training, 3 the joint model (with the per-sequence refits); 4 place recognition
is `recognition`'s, 5 PoseNet `posenet`'s. Each `section_*` writes its Markdown into the `Doc` and returns what
`papers.findings` compares with the papers; an absent optional stage gets a sentence saying so instead of its
tables.

Wall-clock times come from the stages' side files (models/siamese/<net>/timing.json, posenet/<room>/timing.csv),
not from the artefacts, which hold none; a run from before the side files existed shows the times its artefacts
still carry, and where neither has them the report says "timing not recorded".
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ..contracts import joint_models
from ..contracts import overlap as overlap_file
from .calibration import calibration_sentence, slopes_and_monotone, transfer_table
from .common import Doc, Inputs, fmt, md_table, nth, read_csv, read_json, read_yaml


# -- sections ------------------------------------------------------------------------------------------------------
def overlap_stats(path: str, positive: float, siamese_t: float) -> dict:
    O = overlap_file.read(path, mmap=True)
    n = O.shape[0]
    i, j = np.triu_indices(n, k=2)
    o = np.asarray(O)[i, j]
    return {
        "frames": n,
        "pairs": len(o),
        "share_pos": float((o >= positive).mean()) if len(o) else np.nan,
        "share_T": float((o >= siamese_t).mean()) if len(o) else np.nan,
    }


def section_data(doc: Doc, inp: Inputs, config: dict) -> None:
    positive = config["eval"]["positive_overlap"]
    T = config["siamese"]["positive_overlap"]
    doc.h(2, "1. Data sets and roles")
    rows = []
    for key, role, npy in zip(inp.overlap_keys, inp.overlap_roles, inp.overlap_npy):
        st = overlap_stats(npy, positive, T)
        rows.append(
            {
                "sequence": key,
                "role": role,
                "kind": "real" if key in inp.import_keys else "synthetic",
                "frames": st["frames"],
                "pairs (gap > 1)": st["pairs"],
                f"O >= {positive:g}": st["share_pos"],
                f"O >= {T:g} (T)": st["share_T"],
            }
        )
    for key, role in inp.other_roles.items():
        rows.append(
            {
                "sequence": key,
                "role": role,
                "kind": "synthetic",
                "frames": np.nan,
                "pairs (gap > 1)": np.nan,
                f"O >= {positive:g}": np.nan,
                f"O >= {T:g} (T)": np.nan,
            }
        )
    doc.add(
        f"Every sequence of the run, its role, and the share of non-consecutive pairs that overlap "
        f"(O >= {positive:g}: a place-recognition positive; O >= {T:g}: a Siamese positive pair).",
        "",
    )
    t = pd.DataFrame(rows)
    if not t.empty:
        for c in ("frames", "pairs (gap > 1)"):
            t[c] = t[c].astype("Int64")
    doc.add(*md_table(t))
    if inp.imports:
        doc.add("", "Real sequences (as imported; `import.yaml`):", "")
        irows = []
        for key, p in zip(inp.import_keys, inp.imports):
            y = read_yaml(p)
            flat = {k: v for k, v in y.items() if not isinstance(v, (dict, list))}
            irows.append({"sequence": key, **{k: flat[k] for k in list(flat)[:6]}, "file": doc.link(p)})
        doc.add(*md_table(pd.DataFrame(irows)))
    else:
        doc.add("", "No real data sets in this configuration (`datasets: []`): all results are on synthetic rooms.")
    shards = read_csv(inp.shards_summary)
    if shards is not None:
        doc.add("", f"Siamese training and validation pairs ({doc.link(inp.shards_summary)}):", "")
        doc.add(*md_table(shards_table(shards), max_rows=30))
        doc.add("", shards_note(config), "")
    doc.add("", "Overlap distribution of the Siamese pairs:", "")
    doc.img(inp.overlap_hist, "overlap histogram")
    shown = [
        (k, p)
        for k, r, p in zip(inp.overlap_keys, inp.overlap_roles, inp.overlap_png)
        if r in ("evaluation", "calibration")
    ]
    if shown:
        doc.add("", "Overlap matrices of the evaluated sequences (loop closures are off-diagonal bands):", "")
        doc.add(
            " ".join(
                f'<img src="{doc.rel(p)}" alt="{k}" width="200" title="{k}">' for k, p in shown if Path(p).exists()
            )
        )
    others = [
        (k, p)
        for k, r, p in zip(inp.overlap_keys, inp.overlap_roles, inp.overlap_png)
        if r not in ("evaluation", "calibration") and Path(p).exists()
    ]
    if others:
        doc.add("", "Other overlap matrices: " + ", ".join(doc.link(p, k) for k, p in others))


def shards_table(shards: pd.DataFrame) -> pd.DataFrame:
    """The split totals of shards/summary.csv (its `all` rows) transposed, a column per split."""
    tot = shards[shards["trajectory"] == "all"].drop(columns=["trajectory"]).set_index("split")
    rows = [
        {
            "pairs of the split": c,
            **{split: (int(v) if np.issubdtype(tot[c].dtype, np.integer) else v) for split, v in tot[c].items()},
        }
        for c in tot.columns
    ]  # row by row: counts stay integers, shares floats
    return pd.DataFrame(rows, dtype=object)


def shards_note(config: dict) -> str:
    """How the Siamese pairs were drawn, from the config (the summary holds the resulting counts and shares)."""
    sh, T, low = config["shards"], config["siamese"]["positive_overlap"], config["eval"]["positive_overlap"]
    gap = sh["positive_min_gap_s"]
    gap_txt = "the evaluation's revisit gap" if gap is None else f"{gap:g} s"
    band = "left out" if sh["ignore_band"] else "negatives (as in the paper)"
    room = (
        "a room training may use too: allow_seen_rooms" if config["allow_seen_rooms"] else "a room training never sees"
    )
    train = list(config["roles"].get("siamese_train") or [])
    rooms = sorted({t.split("/")[0] for t in train})
    return (
        f"Training pairs come from {len(train)} trajectories in {len(rooms)} rooms. "
        f"Positives have O > {T:g}, drawn only from frames more than {gap_txt} apart; "
        f"{100 * sh['hard_negative_share']:.0f} % of the negatives are hard (O < {low:g}, cameras within "
        f"{sh['hard_max_distance_m']:g} m and {sh['hard_max_angle_deg']:g} deg); pairs with {low:g} <= O <= {T:g} "
        f"are {band}. Validation pairs ({room}) are drawn the same way. pos_lag_*: share of the positives "
        "by frame lag; neg_O_*: share of the negatives by overlap; hard_share: share of hard negatives. "
        "Which data chose these settings: none (set a priori: the hard share, distance and angle before any run; "
        "the positives' gap is the revisit gap, chosen on the calibration and validation sequences); the "
        "embedded default's training data (4 trajectories in each of its 5 training rooms) was chosen on the "
        "validation room's ROC-AUC with block-bootstrap intervals and on the calibration sequence, never on an "
        "evaluation sequence; docs/study_depth.md compares these choices with the paper's sampling, clean depth, "
        "half the trajectories and twice the rooms."
    )


def _interval(point, low, high, fmt: str = ".3f") -> str:
    """`point [low, high]`; without an interval (a trajectory of fewer than eval.min_blocks blocks) says so."""
    if not np.isfinite(point):
        return "n/a"
    if not (np.isfinite(low) and np.isfinite(high)):
        return f"{point:{fmt}} (no interval: too few blocks)"
    return f"{point:{fmt}} [{low:{fmt}}, {high:{fmt}}]"


def _helps(tr) -> str:
    """Whether the trained net beats its initialisation: "decided" (the interval excludes 0 by more than two Monte
    Carlo errors of its bound), "too close to call" (it excludes 0 by less), else "no"."""
    lo = tr["tmu_low"]
    if not (np.isfinite(lo) and lo > 0):
        return "no"
    return (
        "decided"
        if bool(tr["tmu_decided"])
        else f"too close to call (lower bound {lo:+.4f}, MC error {tr['tmu_low_mc']:.4f})"
    )


def section_validation(doc: Doc, inp: Inputs) -> None:
    """The validation ROC-AUC of each net, trained and untrained, with moving-block intervals and the paired
    difference trained minus untrained (models/siamese/<net>/validation.csv, rule validate_siamese)."""
    rows = []
    for net, path in zip(inp.nets, inp.siamese_validation):
        t = read_csv(path)
        if t is None or t.empty:
            continue
        for traj, g in t.groupby("trajectory", sort=True):
            by = g.set_index("state")
            if not {"trained", "untrained"} <= set(by.index):
                continue
            tr, un = by.loc["trained"], by.loc["untrained"]
            rows.append(
                {
                    "net": net,
                    "validation trajectory": traj,
                    "pairs": int(tr["pairs"]),
                    "trained ROC-AUC": _interval(tr["auc"], tr["low"], tr["high"]),
                    "untrained ROC-AUC": _interval(un["auc"], un["low"], un["high"]),
                    "trained - untrained": _interval(
                        tr["trained_minus_untrained"], tr["tmu_low"], tr["tmu_high"], "+.3f"
                    ),
                    "training helps": _helps(tr),
                    "table": doc.link(path),
                }
            )
    if not rows:
        return
    doc.add("Validation (the unseen validation room's balanced pairs, all of them, fp32):", "")
    doc.add(*md_table(pd.DataFrame(rows)), "")
    doc.add(
        "ROC-AUC of minus the embedding distance (Euclidean for the contrastive loss, of the unit vectors for the "
        "ranking losses) with the evaluation's moving-block bootstrap interval over the trajectory's frames; "
        "trained - untrained: the paired difference on the same replicates, init.pt being the net before training "
        "(its seeded initialisation, or the ImageNet weights with siamese.init: imagenet). training helps: decided "
        "when the interval lies above 0 by more than two Monte Carlo errors of its lower bound (the evaluation's "
        "rule), too close to call when by less, else no. From models/siamese/<net>/validation.csv "
        "(synthloc.validate_siamese, as the studies measure it); the log's val_auc above is a point on a seeded "
        "subset of these pairs.",
        "",
    )


def section_training(doc: Doc, inp: Inputs, config: dict) -> None:
    doc.h(2, "2. Siamese training")
    s = config["siamese"]
    backbone, init, loss = s["backbone"], s["init"], s["loss"]
    branch = (
        f"AlexNet-style Siamese branches (width x{s['width']}"
        if backbone == "alexnet"
        else f"EfficientNet-Lite0 Siamese branches ({'ImageNet' if init == 'imagenet' else 'random'} initialisation"
    )
    doc.add(
        f"{branch}, input {s['input_size']} px, {s['iterations']} iterations; the paper: AlexNet, 227 px, full "
        f"width, 100,000 SGD iterations), {loss.replace('_', '-')} loss on pairs labelled by overlap > "
        f"{s['positive_overlap']:g}."
        + (
            " The loss was chosen by the training study on the validation room and the calibration sequence only "
            "(config/study_training.yaml, docs/study_training.md: the triplet loss beat the contrastive reference "
            "there, decidedly; no variant, this one included, beat its own initialisation decidedly), never on "
            "evaluation sequences."
            if loss == "triplet"
            else ""
        ),
        "",
    )
    rows, untimed = [], []
    for k, (net, lp) in enumerate(zip(inp.nets, inp.train_logs)):
        t = read_csv(lp)
        if t is None or t.empty:
            rows.append({"net": net, "iterations": np.nan})
            continue
        last = t.iloc[-1]
        row = {"net": net, "iterations": int(last.get("iteration", len(t)))}
        for c in ("train_loss", "val_loss", "val_acc", "val_accuracy", "val_auc"):
            if c in t:
                row[f"final {c}"] = last[c]
        if "val_auc" in t and t["val_auc"].notna().any():
            row["best val_auc"] = t["val_auc"].max()
            first = t[t["iteration"] == 0] if "iteration" in t else t.iloc[:0]
            row["untrained val_auc"] = first["val_auc"].iloc[0] if len(first) else np.nan
        row["train s"], row["images/s"] = siamese_timing(nth(inp.siamese_timings, k))
        if not np.isfinite(row["train s"]):
            untimed.append(net)
        row["log"] = doc.link(lp)
        rows.append(row)
    if rows:
        doc.add(*md_table(pd.DataFrame(rows)), "")
        doc.add(
            "untrained val_auc: the same branch at its seeded initialisation (init.pt, iteration 0 of the log) on "
            "the same validation pairs, the bar training must clear. "
            "train s: seconds of the training steps (data loading included, validation and checkpoints not); "
            "images/s: both images of a pair counted.",
            "",
        )
    if untimed:
        doc.add(f"Training time of the {', '.join(untimed)} net: timing not recorded (no timing.json).", "")
    section_validation(doc, inp)
    for net, png in zip(inp.nets, inp.loss_pngs):
        doc.add(f"**{net}** net:", "")
        doc.img(png, f"{net} training curve", 480)
        doc.add("")
    if not inp.nets:
        doc.add("No Siamese training curves in this run.")


def siamese_timing(path: str | None) -> tuple[float, float]:
    """(training seconds, images/s) of a Siamese net from its timing.json; NaN where it is missing (not recorded)."""
    t = read_json(path) or {}
    return _num(t.get("train_seconds")), _num(t.get("images_per_s"))


def _num(x) -> float:
    return np.nan if x is None else float(x)


def intensity_sentence(meta: dict) -> str:
    """Which descriptor the I term reads, as models.json records it (joint.intensity)."""
    i = meta.get("intensity")
    if not i:
        return "I term's descriptor not recorded: no joint models file"
    return f"I from {i['file']}: the {i['method']} method, joint.intensity"


def section_joint(doc: Doc, inp: Inputs, config: dict) -> dict:
    doc.h(2, "3. Joint depth-intensity model")
    comp, coefs = read_csv(inp.comparison), read_csv(inp.coefficients)
    if comp is None or coefs is None:
        doc.add(
            "Not fitted: the configuration has no calibration sequence (`roles.calibration` or a data set "
            "with role `calibration`), so evaluation scores the single modalities only."
        )
        return {"per_sequence": section_per_sequence(doc, inp, config)}
    meta = joint_models.read(inp.models) if inp.models and Path(inp.models).exists() else {}
    j = config["joint"]
    n_boot, n_pairs = meta.get("n_bootstrap", j["n_bootstrap"]), meta.get("bootstrap_pairs", j["bootstrap_pairs"])
    split = meta.get("balance_overlap", config["eval"]["positive_overlap"])
    is_mm = comp["estimator"] == "MM"
    mm = comp.loc[is_mm, "estimator_settings"].iloc[0] if is_mm.any() else "MM"
    doc.add(
        calibration_sentence(meta) + f"O regressed on D = ||d_p - d_q|| and I = ||i_p - i_q|| over the calibration "
        f"pairs ({intensity_sentence(meta)}), "
        f"{n_boot} bootstrap fits of {n_pairs} pairs each, balanced between "
        f"O >= {split:g} and the rest; each sample first draws the calibration frames by a moving-block "
        f"bootstrap (blocks of the revisit gap, as in section 4) and then pairs in proportion to how often both "
        f"their frames were drawn, so the coefficients' intervals reflect the frames' dependence. Estimators: "
        f"OLS, and {mm}. "
        f"The MM R^2 is the robust R^2_w of Renaud and Victoria-Feser (2010) as R's `summary.lmrob` reports "
        f"it; both are adjusted by (n - 1) / (n - p). R^2_w and OLS's R^2 measure different things; the "
        f"findings compare the estimators on the ordinary adjusted R^2 of both fits (`plain_adj_r2_mean`).",
        "",
    )
    t = comp[["model", "estimator", "adj_r2_mean", "adj_r2_sd", "paper_adj_r2", "n_fits", "n_failed"]].copy()
    t.columns = ["model", "estimator", "adj. R^2 (mean)", "sd", "paper", "fits", "failed"]
    doc.add(
        f"Mean adjusted R^2 ({doc.link(inp.comparison)}; the paper's O ~ D and O ~ I values do not name "
        f"their estimator, so they stand beside both):",
        "",
    )
    doc.add(*md_table(t))
    c = coefs.copy()
    c["mean +- sd"] = [f"{m:.4f} +- {s:.4f}" if np.isfinite(s) else f"{m:.4f}" for m, s in zip(c["mean"], c["sd"])]
    c["CI"] = [f"[{lo:.4f}, {hi:.4f}]" for lo, hi in zip(c["ci_low"], c["ci_high"])]
    c = c[["model", "estimator", "term", "mean +- sd", "CI", "share_p_below_alpha", "significant"]]
    c.columns = [
        "model",
        "estimator",
        "term",
        "mean +- sd",
        f"{j['ci']:.0%} bootstrap CI",
        f"share p < {j['alpha']:g}",
        "significant (CI excludes 0)",
    ]
    doc.add("", f"Coefficients over the bootstrap fits ({doc.link(inp.coefficients)}):", "")
    doc.add(*md_table(c))
    if inp.models:
        doc.add(
            "", f"Mean coefficients used for scoring: {doc.link(inp.models)} (models {', '.join(j['eval_models'])})."
        )
    slopes_and_monotone(doc, meta, comp)
    return {"comparison": comp, "coefficients": coefs, "per_sequence": section_per_sequence(doc, inp, config)}


def read_per_sequence(paths: Sequence[str]) -> pd.DataFrame | None:
    """The per-sequence model comparisons (joint/per_sequence/*.csv) as one table, or None."""
    frames = [f for f in (read_csv(p) for p in paths) if f is not None and not f.empty]
    return pd.concat(frames, ignore_index=True) if frames else None


def section_per_sequence(doc: Doc, inp: Inputs, config: dict) -> pd.DataFrame | None:
    """Adjusted R^2 of every model refitted on each evaluated sequence alone (a diagnostic table)."""
    ps = read_per_sequence(inp.per_sequence)
    if ps is None:
        return None
    n = config["joint"]["per_sequence_bootstrap"]
    ok = ps[ps["n_fits"] > 0]
    doc.add(
        "",
        f"The same comparison refitted on each evaluated sequence alone ({n} balanced bootstrap fits per "
        f"model and estimator; a diagnostic of how much depth and intensity explain of overlap from room to "
        f"room, not used for scoring). Mean adjusted R^2, OLS / MM:",
        "",
    )
    if not ok.empty:
        w = ok.pivot_table(
            index=["sequence", "role", "positive_rate"],
            columns=["model", "estimator"],
            values="adj_r2_mean",
            sort=False,
        )
        t = pd.DataFrame(index=w.index)
        for model in dict.fromkeys(ok["model"]):
            o = w.get((model, "OLS"), pd.Series(np.nan, index=w.index))
            m = w.get((model, "MM"), pd.Series(np.nan, index=w.index))
            t[f"O ~ {model}"] = [f"{fmt(a, 2)} / {fmt(b, 2)}" for a, b in zip(o, m)]
        doc.add(*md_table(t.reset_index().rename(columns={"positive_rate": "p"})))
    transfer_table(doc, ps, config["joint"]["eval_models"])
    skipped = ps[ps["n_fits"] <= 0].drop_duplicates("sequence")
    for _, r in skipped.iterrows():
        doc.add("", f"- {r['sequence']}: not fitted ({r.get('note', '')}).")
    return ps
