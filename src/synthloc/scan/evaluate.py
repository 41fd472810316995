"""Judge and write a scan's relocalisations: per-query errors, block-bootstrap intervals, accuracy against
confidence, and the predictions as TUM files.

Errors: translation |t_est - t_true| (m) and rotation angle of R_true^T R_est (deg). Intervals come from the
moving-block bootstrap over consecutive queries (`synthloc.blockboot.FrameBootstrap.from_timestamps`: blocks of
`block_s` seconds, one set of draws per query sequence, reused by every measure and method, so refined and coarse
are paired: `refined_minus_coarse` holds their differences with intervals). The median of a replicate is the
weighted median under its frame multiplicities; shares are the weighted means. "Within 5 cm / 5 deg" is
t <= 0.05 m and angle <= 5 deg.

Outputs (`write_outputs`, one folder written atomically), in the world frame of the poses the user gave:
- `predictions.txt`: TUM (evo reads it), one row per query, the refined pose, refused queries included;
- `relocalised.txt`: TUM, the accepted queries only; `coarse.txt`: TUM, the top-ranked coarse candidates;
- `baseline_nearest_icp.txt`: TUM, the baseline's poses (ICP from the top-1 retrieved mapping frame alone,
  `candidates.nearest_icp`), when the run has it;
- `predictions.csv`: one row per query: timestamp, status (`relocalised` or `not relocalised`), confidence, the
  fit (inlier fraction, residual, iterations, converged) and, with ground truth, its errors; with the baseline
  its confidence, the mapping frame it started from and, with ground truth, its errors (`nearest_icp_*`);
- `summary.json`: the threshold and its evidence, the measures with intervals, the timings; `baselines`: per
  baseline its measures and the full chain minus the baseline, paired on the same bootstrap draws;
- `confidence_curve.csv`: per threshold, the share of queries accepted and of accepted ones right.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..blockboot import FrameBootstrap, paired_difference, percentile_interval

WITHIN = ((0.05, 5.0), (0.10, 10.0))


def pose_errors(T_est: np.ndarray, T_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(translation error m, rotation error deg) of (N, 4, 4) estimates against (N, 4, 4) truths."""
    A, B = np.asarray(T_est, np.float64), np.asarray(T_true, np.float64)
    t = np.linalg.norm(A[:, :3, 3] - B[:, :3, 3], axis=1)
    c = (np.einsum("nij,nij->n", A[:, :3, :3], B[:, :3, :3]) - 1.0) / 2.0
    return t, np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def weighted_median(x: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Per row of weights W (B, n), the median of x (n,) under them (the mean of the two middle values on a tie)."""
    order = np.argsort(x, kind="stable")
    s = np.asarray(x, np.float64)[order]
    cum = np.cumsum(np.asarray(W, np.float64)[:, order], axis=1)
    half = cum[:, -1:] / 2.0
    lo = np.argmax(cum >= half - 1e-9, axis=1)
    hi = np.argmax(cum > half + 1e-9, axis=1)
    return (s[lo] + s[hi]) / 2.0


def _interval(point: float, reps: np.ndarray, ci: float) -> dict:
    lo, hi = percentile_interval(reps, ci) if len(reps) else (float("nan"), float("nan"))
    return {"point": float(point), "low": lo, "high": hi}


def _measures(t: np.ndarray, r: np.ndarray, M: np.ndarray) -> dict[str, tuple[float, np.ndarray]]:
    """name -> (point estimate, replicates under the multiplicities M (B, n)) of every error measure."""
    ones = np.ones((1, len(t)))
    out = {
        "median_t_m": (weighted_median(t, ones)[0], weighted_median(t, M) if len(M) else np.zeros(0)),
        "median_r_deg": (weighted_median(r, ones)[0], weighted_median(r, M) if len(M) else np.zeros(0)),
    }
    for tm, rd in WITHIN:
        ok = ((t <= tm) & (r <= rd)).astype(np.float64)
        out[f"within_{round(tm * 100)}cm_{round(rd)}deg"] = (ok.mean(), (M @ ok) / M.sum(axis=1) if len(M) else M[:, 0])
    return out


def error_measures(t: np.ndarray, r: np.ndarray, boot: FrameBootstrap, ci: float) -> dict:
    """Median translation / rotation error and the shares within 5 cm / 5 deg and 10 cm / 10 deg, with intervals."""
    return {k: _interval(p, reps, ci) for k, (p, reps) in _measures(t, r, boot.M.astype(np.float64)).items()}


def paired_differences(a: tuple, b: tuple, boot: FrameBootstrap, ci: float) -> dict:
    """Measure by measure, A - B (errors (t, r) of two methods on the same queries) with the interval of the
    replicate differences on the same draws (`blockboot.paired_difference`)."""
    M = boot.M.astype(np.float64)
    ma, mb = _measures(*a, M), _measures(*b, M)
    return {k: paired_difference(ma[k][0], ma[k][1], mb[k][0], mb[k][1], ci) for k in ma}


def accuracy_against_confidence(conf, t, r, threshold: float, grid=None) -> tuple[dict, list[dict]]:
    """At the chosen threshold: share of queries accepted and share of the accepted within 5/5 and 10/10; and the
    same at every threshold of `grid` (default 0, 0.05, ..., 1) as rows of a curve."""
    conf = np.asarray(conf, np.float64)

    def at(c: float) -> dict:
        acc = conf >= c
        row = {"threshold": float(c), "share_accepted": float(acc.mean()), "n_accepted": int(acc.sum())}
        for tm, rd in WITHIN:
            ok = (t <= tm) & (r <= rd)
            row[f"accepted_within_{round(tm * 100)}cm_{round(rd)}deg"] = float(ok[acc].mean()) if acc.any() else None
        return row

    grid = np.round(np.linspace(0.0, 1.0, 21), 2) if grid is None else grid
    return at(threshold), [at(float(c)) for c in grid]


def evaluate(timestamps, T_pred, T_coarse, T_true, conf, threshold: float, block: dict, baselines=None) -> dict:
    """The measures of refined and coarse poses (paired on one bootstrap) and accuracy against confidence.

    `baselines`: name -> (poses (N, 4, 4), confidences (N,)) of other methods on the same queries; each gets its
    measures, the full chain minus it (paired on the same draws, `full_chain_minus_baseline`; a positive share or
    a negative median error is the chain's gain) and its accuracy at the chain's threshold (`evaluation.baselines`;
    its errors are `{name}_t_err_m`, `{name}_r_err_deg` among the errors)."""
    boot = FrameBootstrap.from_timestamps(
        np.asarray(timestamps, np.float64), float(block["block_s"]), int(block["n_bootstrap"]), int(block["seed"])
    )
    t, r = pose_errors(T_pred, T_true)
    tc, rc = pose_errors(T_coarse, T_true)
    at, curve = accuracy_against_confidence(conf, t, r, threshold)
    ci = float(block["ci"])
    errors = {"t_m": t, "r_deg": r, "coarse_t_m": tc, "coarse_r_deg": rc}
    compared = {}
    for name, (T_b, conf_b) in (baselines or {}).items():
        tb, rb = pose_errors(T_b, T_true)
        diff = paired_differences((t, r), (tb, rb), boot, ci)
        share = diff["within_5cm_5deg"]
        compared[name] = {
            "measures": error_measures(tb, rb, boot, ci),
            "full_chain_minus_baseline": diff,
            "verdict": verdict(share),
            "at_chain_threshold": accuracy_against_confidence(conf_b, tb, rb, threshold, grid=[])[0],
        }
        errors.update({f"{name}_t_err_m": tb, f"{name}_r_err_deg": rb})
    return {
        "n_queries": int(len(t)),
        "bootstrap": {"block_frames": int(boot.block_len), "n_boot": int(len(boot.M)), "note": boot.feasible.reason},
        "refined": error_measures(t, r, boot, float(block["ci"])),
        "coarse": error_measures(tc, rc, boot, float(block["ci"])),
        "refined_minus_coarse": paired_differences((t, r), (tc, rc), boot, float(block["ci"])),
        "at_threshold": at,
        "curve": curve,
        "baselines": compared,
        "errors": errors,
    }


def verdict(share_diff: dict) -> str:
    """Whether the full chain beats a baseline, from the paired difference (chain minus baseline) in the share
    within 5 cm / 5 deg: `full chain better` when its interval lies above 0, `baseline better` below 0, else
    `not shown either way` (and `no interval` without replicates)."""
    lo, hi = share_diff.get("low"), share_diff.get("high")
    if lo is None or hi is None or not (np.isfinite(lo) and np.isfinite(hi)):
        return "no interval"
    return "full chain better" if lo > 0 else "baseline better" if hi < 0 else "not shown either way"


def _plain(x):
    """JSON-ready copies of numpy values (arrays dropped: they go to the CSV)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items() if not isinstance(v, np.ndarray)}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    return x


def write_outputs(out: str | Path, timestamps, results, threshold, evaluation: dict | None, extra: dict) -> None:
    """Write the prediction files and summary of one scan run as folder `out` (atomically: all files or none; an
    existing folder is replaced).

    `results`: per query a `candidates.Relocalisation` (in timestamp order); `threshold`: a `threshold.Threshold`.
    """
    from ..utils import atomic_dir

    with atomic_dir(out) as tmp:
        _write_files(tmp, timestamps, results, threshold, evaluation, extra)


def _write_files(out: Path, timestamps, results, threshold, evaluation: dict | None, extra: dict) -> None:
    """The files of `write_outputs` into the (temporary) folder `out`."""
    import pandas as pd

    from ..io.poses import write_tum_poses

    ts = np.asarray(timestamps, np.float64)
    T = np.stack([r.T_wc for r in results])
    conf = np.array([r.confidence for r in results])
    acc = conf >= threshold.value
    note = f"synthloc scan: confidence threshold {threshold.value:.4f}; per-query confidence in predictions.csv"
    write_tum_poses(out / "predictions.txt", ts, T, note + "; every query, refused ones included")
    write_tum_poses(out / "relocalised.txt", ts[acc], T[acc], note + "; accepted queries only")
    write_tum_poses(out / "coarse.txt", ts, np.stack([r.T_coarse for r in results]), "synthloc scan: coarse poses")
    table = pd.DataFrame(
        {
            "timestamp": np.round(ts, 6),
            "status": np.where(acc, "relocalised", "not relocalised"),
            "confidence": conf,
            "inlier_fraction": [r.fit.inlier_fraction for r in results],
            "residual_m": [r.fit.residual for r in results],
            "icp_iterations": [r.fit.iterations for r in results],
            "icp_converged": [r.fit.converged for r in results],
            "agreement": [r.agreement for r in results],
        }
    )
    if evaluation is not None:
        for k, v in evaluation["errors"].items():
            table[k] = v
    for k, v in extra.get("columns", {}).items():
        table[k] = v
    baselines = {}
    for name, base in (extra.get("baselines") or {}).items():
        fits = base["fits"]
        Tb, conf_b = np.stack([f.T_wc for f in fits]), np.array([f.inlier_fraction for f in fits])
        write_tum_poses(out / f"baseline_{name}.txt", ts, Tb, f"synthloc scan: baseline {name}: {base['what']}")
        table[f"{name}_confidence"] = conf_b
        table[f"{name}_mapping_timestamp"] = np.round(np.asarray(base["mapping_timestamps"], np.float64), 6)
        baselines[name] = {
            "what": base["what"],
            "poses": f"baseline_{name}.txt",
            "n_queries": len(fits),
            "median_confidence": float(np.median(conf_b)),
            "share_accepted_at_chain_threshold": float((conf_b >= threshold.value).mean()),
            "wall_s": base.get("wall_s"),
            **((evaluation or {}).get("baselines") or {}).get(name, {}),
        }
    table.to_csv(out / "predictions.csv", index=False, float_format="%.6f")
    summary = {"threshold": threshold.summary(), "timing_s": extra.get("timing", {}), "settings": extra.get("settings")}
    if evaluation is not None:
        summary["evaluation"] = {k: v for k, v in evaluation.items() if k not in ("errors", "curve", "baselines")}
        pd.DataFrame(evaluation["curve"]).to_csv(out / "confidence_curve.csv", index=False, float_format="%.6f")
    if baselines:
        summary["baselines"] = baselines
    if extra.get("views") is not None:
        summary["views"] = extra["views"]
    with open(out / "summary.json", "w") as fh:
        json.dump(_plain(summary), fh, indent=2, sort_keys=False)
        fh.write("\n")
    if extra.get("capture") is not None:
        with open(out / "capture.json", "w") as fh:
            json.dump(_plain(extra["capture"]), fh, indent=2)
            fh.write("\n")
    if extra.get("mesh") is not None:  # the fused map, for a viewer and the report's top-down figure
        from ..io.mesh import make_trimesh, save_mesh_ply

        V, F = extra["mesh"]
        save_mesh_ply(make_trimesh(V, F, np.full((len(F), 3), 180, np.uint8)), out / "mesh.ply")
    if extra.get("mapping") is not None:
        t_map, T_map = extra["mapping"]
        write_tum_poses(out / "mapping.txt", t_map, T_map, "synthloc scan: the mapping frames' poses (as given)")
