"""Report section 5 (PoseNet relocalisation, Li et al. 2016) and its findings.

Table II per room, one block of rows per test set (the interpolation ring inside the training coverage, the
extrapolation poses away from it, any real test folder): PoseNet per input, nearest neighbour and mean pose, each
median error with its block-bootstrap interval and the median of the paired per-frame differences to nearest
neighbour with its interval, beside the paper's Table II on the paper-like test set (the first test set of source
posenet_test). `findings` judges the paper's claims on that set and, per test set, whether PoseNet beats retrieval
(Sattler et al. 2019 predict it does not on interpolating test sets). A Table II from before test sets existed (no
`test_set` column) reads as one test set.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .common import Doc, Inputs, md_table, nth, read_csv

# Li et al. 2016, Table II: median translation (m) / rotation (deg) error at night, by input.
PAPER_POSENET = {
    "rgb": ("Dim color", 1.24, 29.10),
    "single": ("Single depth", 0.58, 10.52),
    "triple": ("Triple depth", 0.51, 8.66),
    "normals": ("Normalized depth", 0.41, 7.15),
    "jet": ("Colorized depth", 0.40, 7.49),
}
DEPTH_INPUTS = ("single", "triple", "normals", "jet")


def posenet_times(t: pd.DataFrame, timing_csv: str | None) -> tuple[pd.DataFrame, bool]:
    """Table II with its `train_s` / `infer_ms` columns from the room's timing.csv (by test set, method and input),
    and whether times were found (not recorded without timing.csv)."""
    times = read_csv(timing_csv)
    if times is None:
        return t, False
    keys = [k for k in ("test_set", "method", "input") if k in times.columns and k in t.columns]
    return t.merge(times[[*keys, "train_s", "infer_ms"]], on=keys, how="left"), True


def paper_set(config: dict, t: pd.DataFrame) -> str:
    """The test set that stands beside the paper's Table II: the first of source posenet_test in the table (the
    paper's test trajectories were recorded like its training ones), else the table's first."""
    present = list(dict.fromkeys(t["test_set"]))
    for s in config["posenet"]["test_sets"]:
        if s.get("source") == "posenet_test" and s.get("name") in present:
            return s["name"]
    return present[0]


def ci_cell(row, col: str, digits: int = 2) -> str:
    """'0.54 [0.34, 0.62]' from a column and its _ci_low / _ci_high; the point alone without an interval."""
    x = row.get(col, np.nan)
    if not np.isfinite(x):
        return "-"
    lo, hi = row.get(f"{col}_ci_low", np.nan), row.get(f"{col}_ci_high", np.nan)
    if np.isfinite(lo) and np.isfinite(hi):
        return f"{x:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"
    return f"{x:.{digits}f}"


def display_table(t: pd.DataFrame, paper: str) -> pd.DataFrame:
    """The report's Table II: intervals in the cells, the paper's numbers on the paper-like test set."""
    out = pd.DataFrame({"test set": t["test_set"], "method": t.get("method"), "input": t.get("input")})
    out["n_test"] = t.get("n_test")
    if "median_train_dist_m" in t:
        out["to training (m)"] = t["median_train_dist_m"]
    rows = [r for _, r in t.iterrows()]
    out["median t (m)"] = [ci_cell(r, "median_t_m") for r in rows]
    out["median r (deg)"] = [ci_cell(r, "median_r_deg", 1) for r in rows]
    if "dt_vs_nn_m" in t:
        out["t - NN per frame (m)"] = [ci_cell(r, "dt_vs_nn_m") for r in rows]
        out["r - NN per frame (deg)"] = [ci_cell(r, "dr_vs_nn_deg", 1) for r in rows]
    for c in ("p95_t_m", "p95_r_deg", "within_025m_5deg", "train_s", "infer_ms"):
        if c in t:
            out[c] = t[c]
    out["paper median t / r"] = [
        f"{PAPER_POSENET[i][1]:.2f} m / {PAPER_POSENET[i][2]:.2f} deg"
        if s == paper and i in PAPER_POSENET and str(m).lower().startswith("posenet")
        else "-"
        for s, m, i in zip(t["test_set"], t.get("method", [""] * len(t)), t.get("input", [""] * len(t)))
    ]
    return out


def section_posenet(doc: Doc, inp: Inputs, config: dict) -> dict:
    doc.h(2, "5. PoseNet relocalisation from depth (Li et al. 2016)")
    if not inp.posenet_tables:
        doc.add(
            "PoseNet is disabled in this configuration (no `posenet_train` / `posenet_test` sequences or "
            "`posenet.inputs` is empty): no Table II, CDF or Fig. 5."
        )
        return {}
    pn = config["posenet"]
    doc.add(
        "Test sets: `interpolation` is the posenet_test trajectory, planned like the training ones inside the same "
        "volume (dense training coverage around it, where retrieval can do as well as regression); `extrapolation` "
        f"holds poses at least {pn['extrapolation_min_m']} m from every training position (camera heights "
        f"{pn['extrapolation_height']} m, below the training heights), so it shows how PoseNet and "
        "nearest neighbour degrade away from the training data; 'to training' is the test poses' median distance "
        "to the nearest training position. Test frames are taken at night by a camera with auto-exposure (brighter, "
        "noisier colour; depth unaffected by light, with Kinect-like noise by day and night when `posenet.noise`). "
        f"Intervals: {100 * pn['ci']:.0f} % moving-block bootstrap ({pn['n_bootstrap']} "
        f"replicates, blocks of {pn['block_s']} s of consecutive frames, the same draws for every method "
        "of a test set). 't - NN per frame' is the median over frames of the method's error minus nearest "
        "neighbour's on the same frame: below 0 with its interval, the method beats retrieval.",
        "",
    )
    tables, papers = {}, {}
    rooms = zip(inp.posenet_rooms, inp.posenet_tables, inp.posenet_cdfs, inp.posenet_fig5s)
    for k, (room, tp, cdf, fig5) in enumerate(rooms):
        t = read_csv(tp)
        if t is None:
            doc.add(f"Room {room}: no Table II ({tp} missing).")
            continue
        timing_csv = nth(inp.posenet_timings, k)
        t, timed = posenet_times(t.copy(), timing_csv)
        paper = paper_set(config, t)
        doc.h(3, f"Room {room}")
        doc.add(
            f"Errors per test set ({doc.link(tp)}); the paper's Table II beside the {paper} set (its test frames were "
            "recorded like its training ones):",
            "",
        )
        doc.add(*md_table(display_table(t, paper)), "")
        if timed and timing_csv and Path(timing_csv).exists():
            doc.add(f"train_s (training seconds) and infer_ms (ms an image) from {doc.link(timing_csv)}.", "")
        elif not timed:
            doc.add("Training and inference times (train_s, infer_ms): timing not recorded (no timing.csv).", "")
        doc.img(cdf, f"{room}: cumulative error distributions and error against distance to training", 640)
        doc.add("")
        doc.img(fig5, f"{room}: Fig. 5, training, test and predicted positions per test set", 640)
        tables[room], papers[room] = t, paper
    return {"tables": tables, "paper_sets": papers}


def _posenet_rows(t: pd.DataFrame) -> pd.DataFrame:
    return t[t["method"].astype(str).str.lower().str.startswith("posenet")] if "method" in t else t


def findings(pn_res: dict) -> list[dict]:
    """The paper's PoseNet claims on the paper-like test set, and per test set whether PoseNet beats retrieval."""
    out = []

    def add(claim, paper, ours, verdict):
        out.append({"claim": claim, "paper": paper, "this run": ours, "verdict": verdict})

    def verdict(ok, paper_claim=True):
        if ok is None:
            return "n/a"
        return ("reproduced" if ok else "not reproduced") if paper_claim else ("supported" if ok else "not supported")

    for room, t in pn_res.get("tables", {}).items():
        if "input" not in t or "median_t_m" not in t:
            continue
        paper = pn_res.get("paper_sets", {}).get(room, t["test_set"].iloc[0])
        ps = t[t["test_set"] == paper]
        by = _posenet_rows(ps).drop_duplicates("input").set_index("input")
        depth = [i for i in by.index if i != "rgb"]
        where = f"{room} ({paper})"
        if "rgb" in by.index and depth:
            add(
                f"{where}: every depth encoding beats dim colour (median translation error)",
                "0.40-0.58 m vs 1.24 m",
                ", ".join(f"{i} {by.loc[i, 'median_t_m']:.2f}" for i in by.index) + " m",
                verdict(bool((by.loc[depth, "median_t_m"] < by.loc["rgb", "median_t_m"]).all())),
            )
        if set(DEPTH_INPUTS) <= set(by.index):
            best2 = set(by.loc[list(DEPTH_INPUTS), "median_t_m"].nsmallest(2).index)
            add(
                f"{where}: normals and jet colouring are the best depth encodings",
                "0.41 m, 0.40 m",
                f"best two: {', '.join(sorted(best2))}",
                verdict(best2 == {"normals", "jet"}),
            )
        mean = ps[ps["method"] == "mean_pose"] if "method" in ps else ps.iloc[:0]
        if "rgb" in by.index and len(mean):
            r_rgb, r_mean = float(by.loc["rgb", "median_r_deg"]), float(mean["median_r_deg"].iloc[0])
            hi = float(by.loc["rgb"].get("median_r_deg_ci_high", np.nan))
            bound = hi if np.isfinite(hi) else r_rgb
            add(
                f"{where}: dim colour at night is degraded but informative (its median rotation error, interval "
                "included, below the mean pose's)",
                "1.24 m / 29.1 deg (a constant guess: about 90 deg)",
                f"{by.loc['rgb', 'median_t_m']:.2f} m / {r_rgb:.1f} deg (upper bound {bound:.1f}); mean pose "
                f"{r_mean:.1f} deg",
                verdict(bool(bound < r_mean)),
            )
        if "dt_vs_nn_m" not in t:
            continue
        for s, g in t.groupby("test_set", sort=False):
            pr = _posenet_rows(g)
            pr = pr[pr["input"].isin(DEPTH_INPUTS)]
            if pr.empty:
                continue
            best = pr.loc[pr["median_t_m"].idxmin()]
            lo, hi = best["dt_vs_nn_m_ci_low"], best["dt_vs_nn_m_ci_high"]
            ok = None if not (np.isfinite(lo) and np.isfinite(hi)) else bool(hi < 0)
            add(
                f"{room} ({s}, median distance to training {best.get('median_train_dist_m', np.nan):.2f} m): PoseNet "
                f"({best['input']}, its best depth input) beats nearest-neighbour retrieval frame by frame "
                "(per-frame translation difference, interval below 0)",
                "not tested in the paper (Sattler et al. 2019: retrieval does as well where test poses "
                "interpolate training)",
                f"{best['dt_vs_nn_m']:+.2f} m [{lo:+.2f}, {hi:+.2f}]" if ok is not None else "no interval",
                verdict(ok, paper_claim=False),
            )
    return out
