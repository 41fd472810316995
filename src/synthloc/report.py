"""The run's report: `results/report.md`, read instead of the logs, and the artefact manifest.

It gathers what the stages wrote (data set sizes and roles, overlap histograms, training curves, the joint
model's R^2 and coefficients, the F-scores with their floors and intervals, PoseNet's Table II when PoseNet ran),
sets this run's numbers beside the papers', says which findings it reproduces, lists every departure from the
papers, and ends with provenance (git commit, config digest, package versions, seeds, device, wall time per
stage from `benchmarks/`). Figures and links are relative, so the report reads in place (and on GitHub).
Optional inputs (PoseNet, real data sets, the joint model) may be absent: their sections say so.
"""

from __future__ import annotations

import datetime as _dt
import json
import importlib.metadata as md
import logging
import os
import platform
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pandas as pd
import yaml

from .utils import SynthlocError, atomic_write

log = logging.getLogger("synthloc.report")

PAPER_R2 = [("D", "0.30", "O ~ D (depth only)"), ("I", "0.68", "O ~ I (intensity only)"),
            ("I + D:I", "0.69 (OLS) / 0.70 (MM)", "O ~ I + D:I")]
# Li et al. 2016, Table II: median translation (m) / rotation (deg) error at night, by input.
PAPER_POSENET = {"rgb": ("Dim color", 1.24, 29.10), "single": ("Single depth", 0.58, 10.52),
                 "triple": ("Triple depth", 0.51, 8.66), "normals": ("Normalized depth", 0.41, 7.15),
                 "jet": ("Colorized depth", 0.40, 7.49)}
STAGE_OF_RULE = {"make_scene": "scenes", "plan_trajectory": "trajectories", "render_sequence": "render",
                 "import_dataset": "datasets", "compute_overlap": "overlap", "encode_frames": "shards",
                 "build_shards": "shards", "train_siamese": "siamese", "extract_descriptors": "descriptors",
                 "fit_joint_model": "joint", "summarise_joint": "joint", "fit_joint_per_sequence": "joint",
                 "evaluate_place_recognition": "evaluate", "encode_posenet": "posenet", "train_posenet": "posenet",
                 "evaluate_posenet": "posenet", "summarise_posenet": "posenet", "write_report": "report"}
PACKAGES = ("numpy", "scipy", "pandas", "statsmodels", "scikit-learn", "matplotlib", "torch", "snakemake",
            "trimesh", "embreex", "opencv-python-headless", "pillow", "pyarrow", "pyyaml")


# -- small helpers -------------------------------------------------------------------------------------------------
def fmt(x, nd: int = 3) -> str:
    """A number for a table: fixed decimals, '-' for missing."""
    if x is None or x is pd.NA or (isinstance(x, (float, np.floating)) and not np.isfinite(x)):
        return "-"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        return f"{x:.{nd}f}"
    return str(x).replace("|", "\\|").replace("\n", " ")


def md_table(df: pd.DataFrame, nd: int = 3, max_rows: int | None = None) -> list[str]:
    """A GitHub Markdown table of a DataFrame (floats with `nd` decimals)."""
    if df is None or df.empty:
        return ["(empty)"]
    shown = df if max_rows is None else df.head(max_rows)
    lines = ["| " + " | ".join(fmt(str(c)) for c in shown.columns) + " |",
             "|" + "|".join("---" for _ in shown.columns) + "|"]
    for row in shown.itertuples(index=False):
        lines.append("| " + " | ".join(fmt(v, nd) for v in row) + " |")
    if max_rows is not None and len(df) > max_rows:
        lines.append(f"\n({len(df) - max_rows} more rows in the CSV)")
    return lines


def read_csv(path) -> pd.DataFrame | None:
    if not path or not Path(path).exists():
        return None
    try:
        return pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as e:
        raise SynthlocError(f"{path}: cannot read table ({e})") from None


def read_yaml(path) -> dict:
    if not path or not Path(path).exists():
        return {}
    try:
        return yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as e:
        raise SynthlocError(f"{path}: cannot read YAML ({e})") from None


@dataclass
class Inputs:
    """Everything the report reads (paths; lists in the order of their `*_keys`)."""

    fscores: str | None = None
    fig2: str | None = None
    pr_png: str | None = None
    coefficients: str | None = None
    comparison: str | None = None
    models: str | None = None
    shards_summary: str | None = None
    overlap_hist: str | None = None
    overlap_keys: Sequence[str] = ()
    overlap_roles: Sequence[str] = ()
    overlap_npy: Sequence[str] = ()
    overlap_png: Sequence[str] = ()
    nets: Sequence[str] = ()
    train_logs: Sequence[str] = ()
    loss_pngs: Sequence[str] = ()
    import_keys: Sequence[str] = ()
    imports: Sequence[str] = ()
    meta: Sequence[str] = ()
    posenet_rooms: Sequence[str] = ()
    posenet_tables: Sequence[str] = ()
    posenet_cdfs: Sequence[str] = ()
    posenet_fig5s: Sequence[str] = ()
    other_roles: dict = field(default_factory=dict)  # key -> role of sequences without overlap (PoseNet)
    per_sequence: Sequence[str] = ()  # joint/per_sequence/<seq>.csv: the model comparison refitted per sequence


class Doc:
    """Markdown being written, with paths made relative to the report's folder."""

    def __init__(self, out_md: str | Path):
        self.base = Path(out_md).resolve().parent
        self.lines: list[str] = []

    def rel(self, p: str | Path) -> str:
        return Path(os.path.relpath(Path(p).resolve(), self.base)).as_posix()

    def add(self, *lines: str) -> None:
        self.lines.extend(lines)

    def h(self, level: int, text: str) -> None:
        self.add("", "#" * level + " " + text, "")

    def img(self, p, alt: str, width: int | None = None) -> None:
        if p and Path(p).exists():
            if width:
                self.add(f'<img src="{self.rel(p)}" alt="{alt}" width="{width}">')
            else:
                self.add(f"![{alt}]({self.rel(p)})")
        else:
            self.add(f"*({alt}: not produced in this run)*")

    def link(self, p, text: str | None = None) -> str:
        return f"[{text or Path(p).name}]({self.rel(p)})"

    def text(self) -> str:
        return "\n".join(self.lines).strip() + "\n"


# -- sections ------------------------------------------------------------------------------------------------------
def overlap_stats(path: str, positive: float, siamese_t: float) -> dict:
    O = np.load(path, mmap_mode="r")
    n = O.shape[0]
    i, j = np.triu_indices(n, k=2)
    o = np.asarray(O)[i, j]
    return {"frames": n, "pairs": len(o), "share_pos": float((o >= positive).mean()) if len(o) else np.nan,
            "share_T": float((o >= siamese_t).mean()) if len(o) else np.nan}


def section_data(doc: Doc, inp: Inputs, config: dict) -> None:
    positive = config["eval"]["positive_overlap"]
    T = config["siamese"]["positive_overlap"]
    doc.h(2, "1. Data sets and roles")
    rows = []
    for key, role, npy in zip(inp.overlap_keys, inp.overlap_roles, inp.overlap_npy):
        st = overlap_stats(npy, positive, T)
        rows.append({"sequence": key, "role": role, "kind": "real" if key in inp.import_keys else "synthetic",
                     "frames": st["frames"], "pairs (gap > 1)": st["pairs"], f"O >= {positive:g}": st["share_pos"],
                     f"O >= {T:g} (T)": st["share_T"]})
    for key, role in inp.other_roles.items():
        rows.append({"sequence": key, "role": role, "kind": "synthetic", "frames": np.nan,
                     "pairs (gap > 1)": np.nan, f"O >= {positive:g}": np.nan, f"O >= {T:g} (T)": np.nan})
    doc.add(f"Every sequence of the run, its role, and the share of non-consecutive pairs that overlap "
            f"(O >= {positive:g}: a place-recognition positive; O >= {T:g}: a Siamese positive pair).", "")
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
        doc.add("", "No real data sets in this configuration (`datasets: []`): all results are on synthetic "
                    "rooms.")
    shards = read_csv(inp.shards_summary)
    if shards is not None:
        doc.add("", f"Siamese training pairs ({doc.link(inp.shards_summary)}):", "")
        doc.add(*md_table(shards, max_rows=30))
    doc.add("", "Overlap distribution of the Siamese pairs:", "")
    doc.img(inp.overlap_hist, "overlap histogram")
    shown = [(k, p) for k, r, p in zip(inp.overlap_keys, inp.overlap_roles, inp.overlap_png)
             if r in ("evaluation", "calibration")]
    if shown:
        doc.add("", "Overlap matrices of the evaluated sequences (loop closures are off-diagonal bands):", "")
        doc.add(" ".join(f'<img src="{doc.rel(p)}" alt="{k}" width="200" title="{k}">' for k, p in shown
                         if Path(p).exists()))
    others = [(k, p) for k, r, p in zip(inp.overlap_keys, inp.overlap_roles, inp.overlap_png)
              if r not in ("evaluation", "calibration") and Path(p).exists()]
    if others:
        doc.add("", "Other overlap matrices: " + ", ".join(doc.link(p, k) for k, p in others))


def section_training(doc: Doc, inp: Inputs, config: dict) -> None:
    doc.h(2, "2. Siamese training")
    s = config["siamese"]
    doc.add(f"AlexNet-style Siamese branches (input {s['input_size']} px, width x{s['width']}, "
            f"{s['iterations']} iterations; the paper: 227 px, full width, 100,000 SGD iterations), contrastive "
            f"loss on pairs labelled by overlap >= {s['positive_overlap']:g}.", "")
    rows = []
    for net, lp, png in zip(inp.nets, inp.train_logs, inp.loss_pngs):
        t = read_csv(lp)
        if t is None or t.empty:
            rows.append({"net": net, "iterations": np.nan})
            continue
        last = t.iloc[-1]
        row = {"net": net, "iterations": int(last.get("iteration", len(t)))}
        for c in ("train_loss", "val_loss", "val_acc", "val_auc"):
            if c in t:
                row[f"final {c}"] = last[c]
        if "val_auc" in t and t["val_auc"].notna().any():
            row["best val_auc"] = t["val_auc"].max()
        row["log"] = doc.link(lp)
        rows.append(row)
    if rows:
        doc.add(*md_table(pd.DataFrame(rows)), "")
    for net, png in zip(inp.nets, inp.loss_pngs):
        doc.add(f"**{net}** net:", "")
        doc.img(png, f"{net} training curve", 480)
        doc.add("")
    if not inp.nets:
        doc.add("No Siamese training curves in this run.")


def section_joint(doc: Doc, inp: Inputs, config: dict) -> dict:
    doc.h(2, "3. Joint depth-intensity model")
    comp, coefs = read_csv(inp.comparison), read_csv(inp.coefficients)
    if comp is None or coefs is None:
        doc.add("Not fitted: the configuration has no calibration sequence (`roles.calibration` or a data set "
                "with role `calibration`), so evaluation scores the single modalities only.")
        return {"per_sequence": section_per_sequence(doc, inp, config)}
    meta = json.loads(Path(inp.models).read_text()) if inp.models and Path(inp.models).exists() else {}
    j = config["joint"]
    n_boot, n_pairs = meta.get("n_bootstrap", j["n_bootstrap"]), meta.get("bootstrap_pairs", j["bootstrap_pairs"])
    split = meta.get("balance_overlap", config["eval"]["positive_overlap"])
    doc.add(f"O regressed on D = ||d_p - d_q|| and I = ||i_p - i_q|| over the calibration pairs "
            f"({', '.join(meta.get('calibration', [])) or 'calibration sequences'}), "
            f"{n_boot} bootstrap fits of {n_pairs} pairs each, balanced between "
            f"O >= {split:g} and the rest. Estimators: OLS, and "
            f"{comp.loc[comp['estimator'] == 'MM', 'estimator_settings'].iloc[0] if (comp['estimator'] == 'MM').any() else 'MM'}. "
            f"The MM R^2 is the robust R^2_w of Renaud and Victoria-Feser (2010) as R's `summary.lmrob` reports "
            f"it; both are adjusted by (n - 1) / (n - p).", "")
    t = comp[["model", "estimator", "adj_r2_mean", "adj_r2_sd", "paper_adj_r2", "n_fits", "n_failed"]].copy()
    t.columns = ["model", "estimator", "adj. R^2 (mean)", "sd", "paper", "fits", "failed"]
    doc.add(f"Mean adjusted R^2 ({doc.link(inp.comparison)}; the paper's O ~ D and O ~ I values do not name "
            f"their estimator, so they stand beside both):", "")
    doc.add(*md_table(t))
    c = coefs.copy()
    c["mean +- sd"] = [f"{m:.4f} +- {s:.4f}" if np.isfinite(s) else f"{m:.4f}" for m, s in zip(c["mean"], c["sd"])]
    c["CI"] = [f"[{lo:.4f}, {hi:.4f}]" for lo, hi in zip(c["ci_low"], c["ci_high"])]
    c = c[["model", "estimator", "term", "mean +- sd", "CI", "share_p_below_alpha", "significant"]]
    c.columns = ["model", "estimator", "term", "mean +- sd", f"{j['ci']:.0%} bootstrap CI",
                 f"share p < {j['alpha']:g}", "significant (CI excludes 0)"]
    doc.add("", f"Coefficients over the bootstrap fits ({doc.link(inp.coefficients)}):", "")
    doc.add(*md_table(c))
    if inp.models:
        doc.add("", f"Mean coefficients used for scoring: {doc.link(inp.models)} (models "
                    f"{', '.join(j['eval_models'])}).")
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
    n = config["joint"].get("per_sequence_bootstrap", "?")
    ok = ps[ps["n_fits"] > 0]
    doc.add("", f"The same comparison refitted on each evaluated sequence alone ({n} balanced bootstrap fits per "
                f"model and estimator; a diagnostic of how much depth and intensity explain of overlap from room to "
                f"room, not used for scoring). Mean adjusted R^2, OLS / MM:", "")
    if not ok.empty:
        w = ok.pivot_table(index=["sequence", "role", "positive_rate"], columns=["model", "estimator"],
                           values="adj_r2_mean", sort=False)
        t = pd.DataFrame(index=w.index)
        for model in dict.fromkeys(ok["model"]):
            o = w.get((model, "OLS"), pd.Series(np.nan, index=w.index))
            m = w.get((model, "MM"), pd.Series(np.nan, index=w.index))
            t[f"O ~ {model}"] = [f"{fmt(a, 2)} / {fmt(b, 2)}" for a, b in zip(o, m)]
        doc.add(*md_table(t.reset_index().rename(columns={"positive_rate": "p"})))
    skipped = ps[ps["n_fits"] <= 0].drop_duplicates("sequence")
    for _, r in skipped.iterrows():
        doc.add("", f"- {r['sequence']}: not fitted ({r.get('note', '')}).")
    return ps


def _wide_f1(fs: pd.DataFrame) -> pd.DataFrame:
    """Sequences x methods of 'best F1 [interval]', the best method of each sequence in bold.

    A cell whose interval reaches the all-positive floor 2p/(1+p) is marked with a degree sign: on that
    sequence the method is not told apart from calling every pair a positive.
    """
    fs = fs.copy()
    top = fs.groupby("key")["best_f1"].transform("max")
    cells = []
    for b, lo, hi, t, floor in zip(fs["best_f1"], fs["f1_ci_low"], fs["f1_ci_high"], top, fs["floor_f1"]):
        text = f"{b:.3f} [{lo:.2f}, {hi:.2f}]" if np.isfinite(lo) else fmt(b)
        if (lo if np.isfinite(lo) else b) <= floor + 1e-9:
            text += " \u00b0"
        cells.append(f"**{text}**" if b == t else text)
    fs["cell"] = cells
    methods = list(dict.fromkeys(fs["method"]))
    w = fs.pivot_table(index=["key", "role"], columns="method", values="cell", aggfunc="first", sort=False)
    w = w[methods]
    base = fs.drop_duplicates("key").set_index("key")
    w.insert(0, "floor 2p/(1+p)", [base.loc[k, "floor_f1"] for k, _ in w.index])
    w.insert(0, "p", [base.loc[k, "positive_rate"] for k, _ in w.index])
    return w.reset_index().rename(columns={"key": "sequence"})


def beats(fs: pd.DataFrame, method: str, other: str = "Intensity", role: str = "evaluation") -> tuple[int, int]:
    """(on how many sequences `method`'s best F1 exceeds `other`'s, out of how many) for one role."""
    ev = fs[fs["role"] == role].pivot_table(index="key", columns="method", values="best_f1", sort=False)
    if method not in ev or other not in ev:
        return 0, 0
    both = ev[[method, other]].dropna()
    return int((both[method] > both[other]).sum()), len(both)


def section_eval(doc: Doc, inp: Inputs, config: dict) -> dict:
    doc.h(2, "4. Place recognition")
    fs = read_csv(inp.fscores)
    if fs is None or fs.empty:
        doc.add("No sequence was evaluated (no evaluation or calibration role).")
        return {}
    e = config["eval"]
    nets = sorted(set(fs["network"].dropna()))
    doc.add(f"All non-consecutive pairs of each sequence; positives O >= {e['positive_overlap']:g}; "
            f"{e['thresholds']} equally spaced thresholds between the smallest and largest score; best F1 "
            f"per method (the paper's Fig. 2), with a {e['ci']:.0%} bootstrap interval over pairs "
            f"({e['n_bootstrap']} resamples) and the all-positive floor 2p/(1+p) (dashed in the figure). "
            f"Intensity descriptor: {', '.join(nets)}. Joint methods score pairs by predicted overlap.", "")
    doc.img(inp.fig2, "Best F-score per method and sequence (Fig. 2)")
    doc.add("", "Best F1 [interval] per sequence (columns: methods; the best of each row in bold; \u00b0: the "
                "interval reaches the all-positive floor, so the method is not told apart from calling every "
                "pair a positive):", "")
    doc.add(*md_table(_wide_f1(fs)))
    cols = ["key", "method", "average_precision", "f1_at_calibration_threshold", "recall_at_full_precision"]
    cols += [c for c in fs.columns if c.startswith("recall_at_") and c != "recall_at_full_precision"]
    cols += ["n_queries", "n_queries_excluded"]
    t = fs[cols].astype({c: float for c in cols[2:-2]}).rename(columns={"key": "sequence", "average_precision": "AP",
                                 "f1_at_calibration_threshold": "F1 @ calib. t",
                                 "recall_at_full_precision": "recall @ P=1"})
    doc.add("", f"Threshold-free and transferred measures (F1 @ calib. t: the best-F1 threshold of the "
                f"calibration pairs applied unchanged; Recall@N: each frame queries frames more than "
                f"{e['exclude_window']} frames away, queries without a positive there are excluded and counted):",
            "")
    doc.add(*md_table(t))
    doc.add("", f"Full table: {doc.link(inp.fscores)}. Precision-recall curves:", "")
    doc.img(inp.pr_png, "precision-recall curves")
    counts = {m: beats(fs, m) for m in dict.fromkeys(fs["method"]) if m.startswith("Joint") or m == "Depth"}
    doc.add("", "On how many evaluation sequences each method's best F1 beats the intensity descriptor alone "
                "(the paper: the joint model 12 of 20, depth 4 of 20, against PlacesNet):", "")
    doc.add(*md_table(pd.DataFrame([{"method": m, "beats Intensity": f"{k} of {n}"}
                                    for m, (k, n) in counts.items()])))
    places = any("places" in n.lower() for n in nets)
    if not places:
        doc.add("", "These counts are *not* comparable with the paper's: the intensity descriptor here is "
                    f"{', '.join(nets)}, not the Places205 AlexNet (set `intensity.weights` to a Places file).")
    return {"fscores": fs, "counts": counts, "places": places}


def section_posenet(doc: Doc, inp: Inputs, config: dict) -> dict:
    doc.h(2, "5. PoseNet relocalisation from depth (Li et al. 2016)")
    if not inp.posenet_tables:
        doc.add("PoseNet is disabled in this configuration (no `posenet_train` / `posenet_test` sequences or "
                "`posenet.inputs` is empty): no Table II, CDF or Fig. 5.")
        return {}
    tables = {}
    for room, tp, cdf, fig5 in zip(inp.posenet_rooms, inp.posenet_tables, inp.posenet_cdfs, inp.posenet_fig5s):
        t = read_csv(tp)
        if t is None:
            doc.add(f"Room {room}: no Table II ({tp} missing).")
            continue
        t = t.copy()
        t["paper median t / r"] = [f"{PAPER_POSENET[i][1]:.2f} m / {PAPER_POSENET[i][2]:.2f} deg"
                                   if i in PAPER_POSENET and str(m).lower().startswith("posenet") else "-"
                                   for m, i in zip(t.get("method", [""] * len(t)), t.get("input", [""] * len(t)))]
        keep = [c for c in ("method", "input", "n_test", "median_t_m", "median_r_deg", "mean_t_m", "mean_r_deg",
                            "p95_t_m", "p95_r_deg", "within_025m_5deg", "train_s", "infer_ms",
                            "paper median t / r") if c in t]
        doc.h(3, f"Room {room}")
        doc.add(f"Errors on the night-time (dim) test frames ({doc.link(tp)}), beside the paper's Table II:", "")
        doc.add(*md_table(t[keep]), "")
        doc.img(cdf, f"{room}: cumulative error distributions", 560)
        doc.add("")
        doc.img(fig5, f"{room}: Fig. 5, training, test and predicted positions", 560)
        tables[room] = t
    return {"tables": tables}


def _r2(comp: pd.DataFrame, model: str, est: str) -> float:
    r = comp[(comp["model"] == model) & (comp["estimator"] == est)]
    return float(r["adj_r2_mean"].iloc[0]) if len(r) else np.nan


def findings(joint_res: dict, eval_res: dict, pn_res: dict) -> list[dict]:
    """The papers' claims, this run's numbers, and whether they agree."""
    out = []

    def add(claim, paper, ours, ok):
        verdict = "n/a" if ok is None else ("reproduced" if ok else "not reproduced")
        out.append({"claim": claim, "paper": paper, "this run": ours, "verdict": verdict})

    comp = joint_res.get("comparison")
    if comp is not None:
        d, i = _r2(comp, "D", "OLS"), _r2(comp, "I", "OLS")
        add("intensity explains overlap better than depth (adj. R^2 of O~I vs O~D)", "0.68 vs 0.30",
            f"{i:.2f} vs {d:.2f} (OLS)", bool(i > d) if np.isfinite(i + d) else None)
        idi = _r2(comp, "I + D:I", "OLS")
        add("adding D:I to O~I raises adj. R^2", "0.69 vs 0.68", f"{idi:.2f} vs {i:.2f} (OLS)",
            bool(idi > i) if np.isfinite(idi + i) else None)
        mm = _r2(comp, "I + D:I", "MM")
        add("the robust fit of O ~ I + D:I explains at least as much (MM vs OLS; different R^2 definitions)",
            "0.70 vs 0.69", f"{mm:.2f} vs {idi:.2f}", bool(mm >= idi) if np.isfinite(mm + idi) else None)
        co = joint_res["coefficients"]
        full = co[(co["model"] == "D + I + D:I") & (co["estimator"] == "MM")].set_index("term")
        if not full.empty:
            sig = bool(full.loc[["D", "I", "D:I"], "significant"].astype(bool).all())
            add("all terms of O ~ D + I + D:I significant (MM)", "all highly significant",
                ", ".join(f"{t}: {'yes' if bool(full.loc[t, 'significant']) else 'no'}" for t in ("D", "I", "D:I")),
                sig)
            neg = bool(full.loc["D", "mean"] < 0 and full.loc["I", "mean"] < 0)
            add("overlap decreases with both distances (D, I coefficients < 0, MM)", "yes",
                f"D {full.loc['D', 'mean']:.3f}, I {full.loc['I', 'mean']:.3f}", neg)
    ps = joint_res.get("per_sequence")
    if ps is not None and not ps.empty:
        w = ps[(ps["estimator"] == "OLS") & (ps["n_fits"] > 0)].pivot_table(
            index="sequence", columns="model", values="adj_r2_mean", sort=False)
        if {"D", "I"} <= set(w.columns):
            w = w[["D", "I"]].dropna()
            k, n = int((w["I"] > w["D"]).sum()), len(w)
            add("intensity explains overlap better than depth on each evaluated sequence refitted alone "
                "(OLS; a diagnostic, not in the paper)",
                "0.68 vs 0.30 on its one calibration sequence",
                f"I > D on {k} of {n}; median {w['I'].median():.2f} vs {w['D'].median():.2f}",
                bool(k > n / 2) if n else None)
    fs = eval_res.get("fscores")
    if fs is not None:
        places = eval_res.get("places", False)
        suffix = "" if places else " (intensity is not PlacesNet: not comparable in size)"
        for m, (k, n) in eval_res["counts"].items():
            if m == "Depth":
                add("depth alone beats intensity on a minority of sequences" + suffix, "4 of 20", f"{k} of {n}",
                    (0 < k < n / 2) if n else None)
            elif m.startswith("Joint-MM"):
                add(f"{m} beats intensity on most sequences" + suffix, "12 of 20", f"{k} of {n}",
                    (k > n / 2) if n else None)
        ev = fs[fs["role"] == "evaluation"]
        for model in sorted({m.split("(", 1)[1].rstrip(")") for m in ev["method"] if m.startswith("Joint-")}):
            mm = ev.loc[ev["method"] == f"Joint-MM ({model})", "best_f1"].mean()
            ols = ev.loc[ev["method"] == f"Joint-OLS ({model})", "best_f1"].mean()
            if np.isfinite(mm) and np.isfinite(ols):
                add(f"robust (MM) coefficients of {model} score better than OLS ones (mean best F1)",
                    "MM good, OLS substantially worse", f"{mm:.3f} vs {ols:.3f}", bool(mm >= ols))
    for room, t in pn_res.get("tables", {}).items():
        if "input" not in t or "median_t_m" not in t:
            continue
        if "method" in t:
            t = t[t["method"].astype(str).str.lower().str.startswith("posenet")]
        by = t.drop_duplicates("input").set_index("input")["median_t_m"]
        depth = [i for i in by.index if i != "rgb"]
        if "rgb" in by and depth:
            add(f"{room}: every depth encoding beats dim colour (median translation error)", "0.40-0.58 m vs 1.24 m",
                ", ".join(f"{i} {by[i]:.2f}" for i in by.index) + " m", bool((by[depth] < by["rgb"]).all()))
        if {"normals", "jet", "single", "triple"} <= set(by.index):
            best2 = set(by[["normals", "jet", "single", "triple"]].nsmallest(2).index)
            add(f"{room}: normals and jet colouring are the best depth encodings", "0.41 m, 0.40 m",
                f"best two: {', '.join(sorted(best2))}", best2 == {"normals", "jet"})
    return out


def section_findings(doc: Doc, rows: list[dict]) -> None:
    doc.h(2, "6. This run against the papers")
    if not rows:
        doc.add("No comparable numbers in this run.")
        return
    doc.add(*md_table(pd.DataFrame(rows)))
    k = sum(r["verdict"] == "reproduced" for r in rows)
    n = sum(r["verdict"] != "n/a" for r in rows)
    doc.add("", f"{k} of {n} checked findings reproduced in this run. A small run (the smoke or laptop config) "
                f"is not expected to reproduce the papers' numbers: see the departures below.")


def departures(config: dict, inp: Inputs, nets: Iterable[str]) -> list[str]:
    """Every departure from the papers in this configuration."""
    s, t, d = config["siamese"], config.get("trajectory", {}), config.get("descriptors", {})
    places = config.get("intensity", {}).get("weights")
    real = set(inp.import_keys)
    n_traj = len([k for k in [*inp.overlap_keys, *inp.other_roles] if k not in real])
    out = [
        "Scenes: procedural bathrooms, living rooms and offices generated by synthloc instead of SceneNet's "
        "meshes [6] (not redistributable here); user meshes can be configured (`scenes[].mesh`).",
        f"Trajectories: {n_traj} in this run of {t.get('n_poses', '?')} poses each, every "
        f"{t.get('keep_every', '?')}th kept (paper: 134 trajectories of 3,000 poses, every 10th).",
        f"Siamese AlexNet sized for CPU: input {s['input_size']} px (paper 227), width x{s['width']} "
        f"(paper 1.0), {s['iterations']} iterations (paper 100,000 SGD); optimiser and schedule as the siamese "
        f"stage's training log records.",
        "Intensity descriptor: " + (f"Places AlexNet fc6 from `{places}`." if places else
                                    "no Places205 weights available, so an AlexNet Siamese net trained on the "
                                    "synthetic RGB renders stands in for PlacesNet [25]; the joint-vs-intensity "
                                    "counts are therefore not comparable with the paper's 12 of 20."),
        "The joint RGB-D detector of Gupta et al. [5] is not reproduced (no weights); a learning-free baseline "
        "takes its place: 32x24 grey thumbnails, zero-mean and unit-norm, compared by Euclidean distance.",
        ("Descriptors are L2-normalised before distances (not stated in the paper)." if d.get("l2_normalise", True)
         else "Descriptors are used unnormalised, as the paper appears to."),
        f"Positives are pairs with overlap O >= {config['eval']['positive_overlap']:g}: the paper's text says "
        f"'less than 30 %', which contradicts its use of 30 % as the geometric-alignment threshold; read as a "
        f"slip.",
        "Calibration of the joint model on a held-out synthetic trajectory (config `roles.calibration`) "
        "unless a real calibration sequence is configured; the paper used ICL-NUIM living room 3.",
        "Evaluation on held-out synthetic rooms plus the real sample sequences configured "
        f"({', '.join(inp.import_keys) or 'none'}), not the paper's 20 ICL-NUIM / TUM / SUN3D sequences.",
        "MM-estimator: S-start from statsmodels' deterministic starting sets (Hubert et al. 2012) refined as "
        "robustbase refines its best candidates, instead of R's random subsampling; it reproduces R's lmrob "
        "on the stackloss data. Per-fit p-values come from statsmodels' sandwich covariance (not lmrob's "
        "avar1); significance is judged by the bootstrap percentile interval.",
        "The paper does not say which estimator gave its R^2 of O ~ D and O ~ I; both are reported.",
        "Place-recognition thresholds: the best-F1 interval is a percentile bootstrap over pairs with the "
        "thresholds fixed; F1 at the calibration threshold and Recall@N are additions, not in the paper.",
    ]
    if config.get("overlap", {}).get("method", "fast") == "fast":
        out.append("Overlap by the fast sparse-voxel approximation: on 300 7-Scenes frames mean |dO| 0.0015 "
                   "against the exact KD-tree count and 99.8 % / 99.9 % label agreement at O >= 0.3 / O > 0.75 "
                   "(bench/bench_overlap.py); `overlap.method: exact` gives the exact count.")
    if not config.get("render", {}).get("noise", {}).get("enabled", False):
        out.append("Synthetic depth is noise-free (render.noise.enabled: false).")
    pn = config.get("posenet", {})
    out.append("PoseNet (Li et al.): a synthetic living room rendered with lights on (training) and dim "
               "(test) instead of the authors' Vicon arena; GoogLeNet at CPU size and "
               + ("initialised from the weights given" if pn.get("init_weights") else
                  "trained from scratch (no ImageNet/Places initialisation available)")
               + "; see the PoseNet stage's metrics.json for its solver.")
    return out


def declared_departures(meta_files: Sequence[str]) -> list[str]:
    """Departures the descriptor stage records in its meta.yaml files (`departures:`), once each.

    The L2 normalisation is left out: `departures` states it from the same config key.
    """
    from .descriptors import L2_DEPARTURE

    out: list[str] = []
    for p in meta_files:
        for d in read_yaml(p).get("departures", []) or []:
            if d == L2_DEPARTURE:
                continue
            item = f"Descriptors (as the stage records it): {d.rstrip('.')}."
            if item not in out:
                out.append(item)
    return out


def section_departures(doc: Doc, items: list[str]) -> None:
    doc.h(2, "7. Departures from the papers")
    doc.add(*[f"- {x}" for x in items])


# -- provenance ----------------------------------------------------------------------------------------------------
def git_info(root: str | Path) -> dict:
    def git(*args):
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=20)

    try:
        head = git("rev-parse", "HEAD")
        if head.returncode != 0:
            return {"commit": "unknown (not a git checkout)", "dirty": None}
        dirty = git("status", "--porcelain", "--untracked-files=no").stdout.strip() != ""
        return {"commit": head.stdout.strip(), "dirty": dirty}
    except (OSError, subprocess.SubprocessError):
        return {"commit": "unknown (git not available)", "dirty": None}


def package_versions(names: Sequence[str] = PACKAGES) -> dict:
    out = {"python": platform.python_version()}
    for n in ("synthloc", *names):
        try:
            out[n] = md.version(n)
        except md.PackageNotFoundError:
            out[n] = "not installed"
    return out


def device_info(config: dict) -> str:
    want = config.get("device", "auto")
    try:
        import torch
    except ImportError:
        return f"{want} (torch not importable in the report's environment)"
    if torch.cuda.is_available():
        name = torch.cuda.get_device_name(0)
        return f"{want} -> cuda ({name})" if want in ("auto", "cuda") or want.startswith("cuda") else want
    return f"{want} -> cpu ({os.cpu_count()} cores, {platform.processor() or platform.machine()})"


def wall_times(bench_dir: str | Path) -> pd.DataFrame:
    """Per rule: jobs, total and longest wall seconds from Snakemake's benchmark TSVs (column `s`)."""
    rows = []
    root = Path(bench_dir)
    if not root.exists():
        return pd.DataFrame(columns=["stage", "rule", "jobs", "total_s", "max_s"])
    for f in sorted(root.rglob("*.tsv")):
        rule = f.relative_to(root).parts[0]
        try:
            t = pd.read_csv(f, sep="\t")
        except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError):
            log.warning("%s: unreadable benchmark file, skipped", f)
            continue
        if "s" not in t or t.empty:
            continue
        rows.append((rule, float(t["s"].mean())))
    if not rows:
        return pd.DataFrame(columns=["stage", "rule", "jobs", "total_s", "max_s"])
    df = pd.DataFrame(rows, columns=["rule", "s"])
    g = df.groupby("rule", sort=False)["s"].agg(jobs="size", total_s="sum", max_s="max").reset_index()
    g.insert(0, "stage", [STAGE_OF_RULE.get(r, r) for r in g["rule"]])
    order = list(dict.fromkeys(STAGE_OF_RULE.values()))
    g["_o"] = [order.index(s) if s in order else 99 for s in g["stage"]]
    return g.sort_values(["_o", "rule"]).drop(columns="_o").reset_index(drop=True)


def section_provenance(doc: Doc, config: dict, digest: str, root: str, bench_dir: str, seeds: dict) -> None:
    doc.h(2, "8. Provenance")
    g = git_info(root)
    dirty = {True: " (with uncommitted changes)", False: "", None: ""}[g["dirty"]]
    doc.add(f"- git commit: `{g['commit']}`{dirty}",
            f"- config digest: `{digest}` (synthloc.config.digest of the validated config)",
            f"- written: {_dt.datetime.now(_dt.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')} on "
            f"{platform.node() or 'unknown host'} ({platform.system()} {platform.release()})",
            f"- device: {device_info(config)}",
            f"- seeds: master seed {config.get('seed')}; " + "; ".join(f"{k}: {v}" for k, v in seeds.items()), "")
    v = package_versions()
    doc.add("Package versions:", "")
    doc.add(*md_table(pd.DataFrame([{"package": k, "version": x} for k, x in v.items()])))
    wt = wall_times(bench_dir)
    doc.add("", f"Wall time per rule (from `{doc.rel(bench_dir)}/`; jobs of one rule may have run in parallel):",
            "")
    if wt.empty:
        doc.add("(no benchmark files found)")
    else:
        total = pd.DataFrame([{"stage": "all", "rule": "(sum)", "jobs": int(wt["jobs"].sum()),
                               "total_s": wt["total_s"].sum(), "max_s": wt["max_s"].max()}])
        doc.add(*md_table(pd.concat([wt, total], ignore_index=True), nd=1))


# -- entry point ---------------------------------------------------------------------------------------------------
def seeds_used(config: dict) -> dict:
    return {"scenes": "stable_seed(seed, 'scene', name) unless set per scene",
            "joint bootstrap b": "stable_seed(seed, 'joint', 'bootstrap', b)",
            "best-F1 interval": "stable_seed(seed, 'eval', 'bootstrap', sequence, method)"}


def build(inp: Inputs, config: dict, out_md: str, *, digest: str, root: str, bench_dir: str,
          manifest_name: str = "manifest.tsv") -> str:
    """The report's Markdown text."""
    doc = Doc(out_md)
    doc.add("# synthloc report",
            "",
            "Place recognition with a Siamese depth network trained on synthetic rooms, joined with intensity "
            "by a robust model of overlap (Sizikova et al. 2016), and PoseNet relocalisation from depth "
            "(Li et al. 2016). Every number below was computed by this run; the papers' values stand beside "
            f"them. All artefacts, with sizes and SHA-256: [{manifest_name}]({manifest_name}).")
    section_data(doc, inp, config)
    section_training(doc, inp, config)
    jr = section_joint(doc, inp, config)
    er = section_eval(doc, inp, config)
    pr = section_posenet(doc, inp, config)
    section_findings(doc, findings(jr, er, pr))
    section_departures(doc, departures(config, inp, inp.nets) + declared_departures(inp.meta))
    section_provenance(doc, config, digest, root, bench_dir, seeds_used(config))
    return doc.text()


def write_manifest(results_dir: str | Path, out_path: str | Path) -> None:
    """Every artefact under results/ with size and SHA-256 (synthloc.manifest, imported when needed)."""
    from . import manifest

    manifest.write_manifest(results_dir, out_path)


def write_report(inp: Inputs, config: dict, out_md: str, out_manifest: str, *, results_dir: str, digest: str,
                 root: str, bench_dir: str = "benchmarks") -> None:
    """Rule write_report: report.md, then the manifest of every artefact (the report included)."""
    text = build(inp, config, out_md, digest=digest, root=root, bench_dir=bench_dir,
                 manifest_name=os.path.relpath(Path(out_manifest).resolve(), Path(out_md).resolve().parent))
    with atomic_write(out_md, "w") as fh:
        fh.write(text)
    log.info("report: %s (%d lines)", out_md, text.count("\n"))
    write_manifest(results_dir, out_manifest)
