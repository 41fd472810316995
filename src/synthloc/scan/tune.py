"""Choose the scan's retrieval and ranking settings on the MAPPING frames, never on the queries.

Why: the project's rule is that a default is chosen on training, validation, calibration or mapping data, never
on evaluation or query frames. The settings that decide which coarse poses a query tries and how they are ranked
(`TUNED`: `candidate_yaws`, `candidates`, `refine_top`, `agreement_tau`, `render_stride`, `query_stride`, and
the database: `descriptor`, the depth net file `net` the learned descriptor runs, and whether synthetic `views`
join it) change how often a query is found, so they need
data to be set; this module gives them the scan's own mapping frames
(`synthloc scan-tune MAP --out DIR`; the CLI lives in synthloc.cli.scan, so this stage imports no CLI).

The study (`study`, then `score`): leave-block-out over the mapping frames, as the refusal threshold does
(`threshold.leave_block_out`), but with fewer, larger blocks: the frames (in time order) are cut into
`scan.tune_folds` blocks of consecutive frames (3 by default), and each block is relocalised (`candidates.locate`)
against the map fused from the other blocks alone, with the other blocks as the retrieval database. The fold
count was fixed before any result was seen: with 3 folds a held-out block is a third of the capture, so most of
its frames are far in time from every mapped frame and look at the room from where the rest of the capture did
not stand or look, as a later pass does (with the threshold's 5 folds a block is a fifth and more of its frames
sit next to a mapped neighbour); 2 folds would leave a map of half the frames, much sparser than the full map
the queries meet. The map of a fold (mesh, ICP target, database) is built once and shared by every setting; only
the per-frame relocalisation, the part the settings change, is timed (CPU and wall seconds a frame, one thread).

The later-pass proxy (`scan.tune_withhold_deg`, default [3, 65]): a held-out third of one pass still looks where
the rest of that pass looked (on the shared kitchen a held-out frame's nearest mapping camera is turned 17 deg from
it at the median, and some mapping camera lies within 8 deg), while a later pass comes back 3-65 deg turned from
the nearest mapping frame (issue 23's description of the default scan), the gap that synthetic views and turned
candidates are there to close and that plain leave-block-out cannot see. So each held-out frame also has every
mapping frame of its fold's database whose camera is turned less than an angle drawn for it from U(3, 65) deg
withheld from retrieval, with the synthetic views rendered from those frames (`withheld`); the fused mesh keeps
them (a later pass meets the mapped surfaces, seen from elsewhere). The angles are drawn once from the scan's seed,
so every setting meets the same withholding and the differences stay paired. [0, 0] is plain leave-block-out. The
proxy was added after the queries had shown synthetic views helping a later pass where the plain folds did not;
its range is the issue's a-priori description of a later pass, not a value fitted to anything.

Scores of a setting, over every mapping frame held out once: the share within 5 cm / 5 deg of its own pose (and
within 10 cm / 10 deg), the median translation and rotation errors, and moving-block bootstrap intervals over
blocks of `scan.block_s` seconds of consecutive frames (`blockboot.FrameBootstrap`, one set of draws for every
setting, so that a setting's difference in share to the best is a paired interval, `blockboot.paired_difference`).

The selection rule (`choose`), written down before the study was run:
1. the best setting is the one with the highest share within 5 cm / 5 deg (ties: the lower median translation
   error, then the grid's order);
2. a setting is "not shown worse" than the best when the 95 % interval of its paired difference in share to the
   best reaches 0 (its upper end >= 0); without an interval (too few frames for the bootstrap) only the best is;
3. the chosen setting is the cheapest of those by CPU seconds a frame (ties: the higher share, then grid order).
Cost is CPU time rather than wall time because the machine may be shared: CPU seconds move less with its load.

`GRID` is the study's default grid: the settings before the study (`current`, the defaults that had been tuned on
the default scan's queries), the settings before that tuning as far as the record tells (`pre-tuning`: no turns,
fewer candidates; see config/README.md "Bring your scan"), variants around them, and the database variants of
the chosen strides (the masked depth thumbnail, synthetic views, both). Outputs (`write_outputs`,
one folder written atomically): `tune.csv` (one row per setting), `choice.json` (the rule, the best and chosen
settings, the folds, the bootstrap) and `frames.csv` (per setting and frame: fold, errors, confidence, time).
"""

from __future__ import annotations

import copy
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..utils import SynthlocError

log = logging.getLogger(__name__)

TUNED = (
    "candidate_yaws",
    "candidates",
    "refine_top",
    "agreement_tau",
    "render_stride",
    "query_stride",
    "descriptor",
    "net",
    "views",
)
SHARE = "within_5cm_5deg"
RULE = (
    "best = the highest share within 5 cm / 5 deg (ties: lower median translation error, then grid order); "
    "not shown worse = the 95 % interval of the paired difference in share to the best reaches 0 (only the best "
    "without intervals); chosen = the cheapest of those by CPU s a frame (ties: higher share, then grid order)"
)
YAWS7 = [-60, -40, -20, 0, 20, 40, 60]
_BASE = {
    "candidate_yaws": YAWS7,
    "candidates": 50,
    "refine_top": 5,
    "agreement_tau": 0.10,
    "render_stride": 8,
    "query_stride": 4,
    "descriptor": "depth_thumbnail",
    "net": None,
    "views": {"enabled": False},
}
_COARSE = {**_BASE, "render_stride": 16, "query_stride": 8}
GRID = [  # every tuned key given explicitly, so the table does not depend on the defaults of the day
    {"name": "pre-tuning", **_BASE, "candidate_yaws": [0], "candidates": 10, "refine_top": 3},
    {"name": "yaws3-c20", **_BASE, "candidate_yaws": [-30, 0, 30], "candidates": 20, "refine_top": 3},
    {"name": "yaws7-c20", **_BASE, "candidates": 20},
    {"name": "current", **_BASE},
    {"name": "current-top3", **_BASE, "refine_top": 3},
    {"name": "yaws13", **_BASE, "candidate_yaws": list(range(-90, 91, 15))},
    {"name": "tau0.05", **_BASE, "agreement_tau": 0.05},
    {"name": "coarse-strides", **_COARSE},
    # the database (issue 23 part 2): the masked depth thumbnail, synthetic views, both (the views' own settings
    # are the schema's a-priori defaults)
    {"name": "masked", **_COARSE, "descriptor": "depth_masked"},
    {"name": "views", **_COARSE, "views": {"enabled": True}},
    {"name": "masked-views", **_COARSE, "descriptor": "depth_masked", "views": {"enabled": True}},
]


# -- the grid ------------------------------------------------------------------------------------------------------
def read_grid(spec) -> list[dict]:
    """The grid from a YAML file name, YAML text or a list: a list of mappings, each of some `TUNED` keys and an
    optional `name` (default `setting<k>`); names must be unique."""
    import yaml

    if spec is None:
        return copy.deepcopy(GRID)
    if isinstance(spec, (str, Path)):
        p = Path(spec)
        try:
            text = p.read_text() if p.is_file() else str(spec)
        except OSError as e:
            raise SynthlocError(f"--grid {spec}: {e.strerror or e}") from None
        try:
            spec = yaml.safe_load(text)
        except yaml.YAMLError as e:
            raise SynthlocError(f"--grid: not YAML ({str(e).splitlines()[0]})") from None
    if not isinstance(spec, list) or not spec:
        raise SynthlocError(f"scan-tune grid: expected a non-empty list of settings (mappings of {', '.join(TUNED)})")
    out = []
    for k, s in enumerate(spec):
        if not isinstance(s, dict):
            raise SynthlocError(f"scan-tune grid setting {k}: expected a mapping of {', '.join(TUNED)}, got {s!r}")
        name = str(s.get("name", f"setting{k}"))
        unknown = sorted(set(s) - set(TUNED) - {"name"})
        if unknown:
            raise SynthlocError(
                f"scan-tune grid setting {name}: unknown key {', '.join(map(repr, unknown))} (a setting may set "
                f"{', '.join(TUNED)})"
            )
        out.append({"name": name, **{key: s[key] for key in TUNED if key in s}})
    names = [s["name"] for s in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SynthlocError(f"scan-tune grid: setting name {', '.join(dup)} given twice")
    return out


def setting_blocks(base: dict, grid: list[dict]) -> list[tuple[str, dict]]:
    """(name, the completed `scan` block: `base` with the setting's keys on top) of every setting, validated by the
    schema (an error names the setting and the config key)."""
    from ..schema import complete
    from .retrieval import check_descriptor

    out = []
    for s in read_grid(grid):
        over = {k: v for k, v in s.items() if k != "name"}
        try:
            b = complete({**base, **over}, "scan")
            check_descriptor(b)
        except SynthlocError as e:
            raise SynthlocError(f"scan-tune grid setting {s['name']}: {e}") from None
        out.append((s["name"], b))
    return out


def fold_blocks(n: int, folds: int) -> list[np.ndarray]:
    """The frames 0..n-1 in `folds` blocks of consecutive frames (sizes differ by at most one)."""
    if int(folds) < 2 or n < 2 * int(folds):
        raise SynthlocError(
            f"scan-tune: {n} mapping frames are too few for config key scan.tune_folds = {folds} (need at least 2 "
            "folds and 2 frames a block)"
        )
    return np.array_split(np.arange(n), int(folds))


# -- the study -----------------------------------------------------------------------------------------------------
@dataclass
class Trial:
    """One setting's relocalisations of every held-out mapping frame: poses, confidences, CPU and wall s a frame;
    per frame the later-pass proxy's angle (deg) and how many mapping frames it withheld (`withheld`)."""

    name: str
    block: dict
    T_wc: np.ndarray
    confidence: np.ndarray
    cpu_s: np.ndarray
    wall_s: np.ndarray
    withhold_deg: np.ndarray | None = None
    n_withheld: np.ndarray | None = None


def fold_map(seq, idx, base: dict, depths, threads: int = 1):
    """(mesh vertices, faces, ICP target, free space) of the frames `idx` (their depths given), built once a
    fold."""
    from ..utils import stable_seed
    from .refine import ICPSettings, MapTarget
    from .scanmap import fuse_mesh

    stats: dict = {}
    V, F = fuse_mesh(depths, seq.intrinsics, seq.poses[idx], base, stats)
    target = MapTarget.from_mesh(V, F, ICPSettings.from_block(base), stable_seed(base["seed"], "scan", "map"), threads)
    return V, F, target, stats["free_space"]


def fold_database(seq, idx, depths, V, F, free, block: dict, cache: dict):
    """The fold's retrieval database as a setting builds it (its `descriptor`, its `views`), once per distinct
    pair in `cache`."""
    from .retrieval import database_from_frames, frame_colours
    from .views import view_database

    key = (block["descriptor"], json.dumps(block["views"], sort_keys=True))
    if key not in cache:
        K, P, ts = seq.intrinsics, seq.poses[idx], seq.timestamps[idx]
        colours = frame_colours(seq, idx, block, f"mapping frames of {getattr(seq, 'name', 'the scan')}")
        db = database_from_frames(depths, K, P, ts, block, colours)
        if block["views"]["enabled"]:
            db = db.extend(view_database(V, F, K, P, ts, free, block)[0])
        cache[key] = db
    return cache[key]


def withhold_angles(n: int, base: dict) -> np.ndarray:
    """The later-pass proxy's angle (deg) of each of n held-out mapping frames: U(low, high) of
    `scan.tune_withhold_deg`, drawn once from the scan's seed, so every setting meets the same withholding (paired);
    zeros for [0, 0]."""
    from ..utils import stable_seed

    lo, hi = (float(x) for x in base["tune_withhold_deg"])
    if lo > hi:
        raise SynthlocError(f"config key scan.tune_withhold_deg: [{lo:g}, {hi:g}] is no range (low above high)")
    if hi <= 0:
        return np.zeros(n)
    return np.random.default_rng(stable_seed(base["seed"], "scan", "tune", "withhold")).uniform(lo, hi, n)


def withheld(db, rest_poses: np.ndarray, rest_ts: np.ndarray, pose: np.ndarray, angle: float):
    """(bool mask over the database `db`, mapping frames withheld): the fold's mapping frames whose camera is turned
    less than `angle` deg from `pose`, and every synthetic view rendered from one of them (a view carries its
    frame's timestamp), withheld; (None, 0) when nothing is, or when everything would be (then the frame is
    relocalised with nothing withheld and the count says 0)."""
    from .evaluate import pose_errors

    if angle <= 0 or not len(rest_poses):
        return None, 0
    _, r = pose_errors(np.repeat(np.asarray(pose)[None], len(rest_poses), axis=0), rest_poses)
    ts = np.asarray(rest_ts)[r < angle]
    mask = np.isin(db.timestamps, ts)
    if not mask.any() or mask.all():
        return None, 0
    return mask, int(len(ts))


def map_for(V, F, target, db, K, block: dict, renderers: dict):
    """The fold's map as one setting sees it: the shared ICP target with the setting's query side (its
    `query_stride`; nothing on the map side is tuned) and a renderer at its `render_stride` (one a stride)."""
    from ..render import Renderer
    from .refine import ICPSettings
    from .scanmap import ScanMap

    s = ICPSettings.from_block(block)
    map_side = ("voxels", "max_distances", "map_points", "normal_neighbors")
    if any(getattr(s, k) != getattr(target.settings, k) for k in map_side):
        raise SynthlocError("scan-tune: a grid setting changes the map side of ICP (not a tuned key)")
    t = copy.copy(target)
    t.settings = s
    rs = int(block["render_stride"])
    if rs not in renderers:
        renderers[rs] = Renderer(V, F, K.strided(rs), colour=False)
    return ScanMap(V, F, t, renderers[rs], K.strided(rs), rs, db)


def study(seq, idx, base: dict, grid=None, threads: int = 1, depths=None) -> tuple[list[Trial], list[np.ndarray]]:
    """Relocalise every mapping frame `idx` of `seq`, block by block, against the map of the other blocks, once per
    grid setting. `base`: the completed `scan` block (its `tune_folds`); `depths`: the frames' depths (idx order).
    Returns the trials (grid order) and the folds (positions into idx)."""
    from .candidates import locate

    idx = np.asarray(idx, np.int64)
    blocks = setting_blocks(base, grid)
    folds = fold_blocks(len(idx), base["tune_folds"])
    depths = [seq.depth(int(i)) for i in idx] if depths is None else list(depths)
    n = len(idx)
    angles = withhold_angles(n, base)
    trials = [
        Trial(nm, b, np.zeros((n, 4, 4)), np.zeros(n), np.zeros(n), np.zeros(n), angles, np.zeros(n, np.int64))
        for nm, b in blocks
    ]
    for f, held in enumerate(folds):
        rest = np.setdiff1d(np.arange(n), held)
        t0 = time.perf_counter()
        rest_depths = [depths[k] for k in rest]
        V, F, target, free = fold_map(seq, idx[rest], base, rest_depths, threads)
        log.info("tune fold %d/%d: map of %d frames (%.1f s)", f + 1, len(folds), len(rest), time.perf_counter() - t0)
        renderers: dict = {}
        databases: dict = {}
        for tr in trials:
            db = fold_database(seq, idx[rest], rest_depths, V, F, free, tr.block, databases)
            m = map_for(V, F, target, db, seq.intrinsics, tr.block, renderers)
            rest_poses, rest_ts = seq.poses[idx[rest]], seq.timestamps[idx[rest]]
            for k in held:
                excl, tr.n_withheld[k] = withheld(db, rest_poses, rest_ts, seq.poses[idx[k]], angles[k])
                c0, w0 = time.process_time(), time.perf_counter()
                c = seq.rgb_paths[int(idx[k])] if tr.block["descriptor"] == "orb_bow" else None
                r, _ = locate(m, depths[k], seq.intrinsics, tr.block, exclude=excl, colour=c)
                tr.cpu_s[k], tr.wall_s[k] = time.process_time() - c0, time.perf_counter() - w0
                tr.T_wc[k], tr.confidence[k] = r.T_wc, r.confidence
            log.info(
                "tune fold %d/%d, %s: %d frames, %.2f s CPU a frame",
                f + 1,
                len(folds),
                tr.name,
                len(held),
                tr.cpu_s[held].mean(),
            )
    return trials, folds


# -- scores and the choice ----------------------------------------------------------------------------------------
def best_of(share: np.ndarray, median_t: np.ndarray) -> int:
    """The highest share (ties: the lower median translation error, then the first)."""
    return int(np.lexsort((np.arange(len(share)), median_t, -share))[0])


def choose(rows: list[dict]) -> tuple[int, int]:
    """(best, chosen) row indices by the module's rule. Each row needs `within_5cm_5deg` (share), `median_t_m`,
    `cpu_s_per_frame` and `diff_high` (upper end of the interval of its paired difference in share to the best
    row; NaN without an interval; the best's own is ignored)."""
    if not rows:
        raise SynthlocError("scan-tune: no settings to choose from (the grid is empty)")
    share = np.array([float(r[SHARE]) for r in rows])
    best = best_of(share, np.array([float(r["median_t_m"]) for r in rows]))
    ok = np.array([k == best or float(r["diff_high"]) >= 0 for k, r in enumerate(rows)])  # NaN >= 0 is False
    cost = np.array([float(r["cpu_s_per_frame"]) for r in rows])
    cand = np.flatnonzero(ok)
    chosen = int(cand[np.lexsort((cand, -share[cand], cost[cand]))[0]])
    return best, chosen


def score(trials: list[Trial], seq, idx, folds, base: dict) -> tuple[list[dict], dict]:
    """The table (one row per setting, grid order; `best` and `chosen` marked) and the bootstrap's description."""
    from ..blockboot import FrameBootstrap, paired_difference, percentile_interval
    from .evaluate import _measures, pose_errors

    idx = np.asarray(idx, np.int64)
    ci = float(base["ci"])
    boot = FrameBootstrap.from_timestamps(
        seq.timestamps[idx], float(base["block_s"]), int(base["n_bootstrap"]), int(base["seed"])
    )
    M = boot.M.astype(np.float64)
    meas = []
    for tr in trials:
        t, r = pose_errors(tr.T_wc, seq.poses[idx])
        meas.append(_measures(t, r, M))
    rows = []
    for tr, m in zip(trials, meas):
        row = {"setting": tr.name}
        for k in TUNED:  # views: whether they join the database (their own settings are a priori)
            row[k] = bool(tr.block[k]["enabled"]) if k == "views" else tr.block[k]
        row["n_frames"] = len(idx)
        for key in (SHARE, "within_10cm_10deg"):
            p, reps = m[key]
            lo, hi = percentile_interval(reps, ci) if len(reps) else (np.nan, np.nan)
            row.update({key: float(p), f"{key}_low": lo, f"{key}_high": hi})
        row["median_t_m"], row["median_r_deg"] = float(m["median_t_m"][0]), float(m["median_r_deg"][0])
        row["cpu_s_per_frame"], row["wall_s_per_frame"] = float(tr.cpu_s.mean()), float(tr.wall_s.mean())
        rows.append(row)
    share = np.array([r[SHARE] for r in rows])
    best = best_of(share, np.array([r["median_t_m"] for r in rows]))
    for k, row in enumerate(rows):
        if len(M):
            d = paired_difference(share[k], meas[k][SHARE][1], share[best], meas[best][SHARE][1], ci)
            row.update(diff_to_best=d["diff"], diff_low=d["low"], diff_high=d["high"])
        else:
            row.update(diff_to_best=float(share[k] - share[best]), diff_low=np.nan, diff_high=np.nan)
    b, c = choose(rows)
    for k, row in enumerate(rows):
        row["best"], row["chosen"] = k == b, k == c
    info = {
        "block_frames": int(boot.block_len),
        "n_boot": int(len(M)),
        "ci": ci,
        "note": boot.feasible.reason,
        "folds": [[int(f[0]), int(f[-1])] for f in folds],
    }
    return rows, info


# -- files ---------------------------------------------------------------------------------------------------------
def _plain(x):
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, (np.integer, np.bool_)):
        return x.item()
    return x


def withhold_summary(trial: Trial, base: dict) -> dict:
    """The later-pass proxy as run: the angle range, the median angle drawn, the frames it withheld (median a held-out
    frame) and the held-out frames relocalised with nothing withheld."""
    a = np.asarray(trial.withhold_deg if trial.withhold_deg is not None else [], np.float64)
    w = np.asarray(trial.n_withheld if trial.n_withheld is not None else [], np.int64)
    return {
        "range_deg": [float(x) for x in base["tune_withhold_deg"]],
        "median_deg": float(np.median(a)) if len(a) else None,
        "median_frames_withheld": float(np.median(w)) if len(w) else None,
        "frames_with_nothing_withheld": int((w == 0).sum()),
    }


def write_outputs(out, rows, info, trials, seq, idx, folds, base: dict, command: str | None = None) -> dict:
    """tune.csv, choice.json and frames.csv into the folder `out` (atomically); returns the choice."""
    import pandas as pd

    from ..utils import atomic_dir
    from .evaluate import pose_errors

    idx = np.asarray(idx, np.int64)
    best = next(r for r in rows if r["best"])
    chosen = next(r for r in rows if r["chosen"])
    choice = {
        "rule": RULE,
        "chosen": {"setting": chosen["setting"], **{k: chosen[k] for k in TUNED}},
        "best": {"setting": best["setting"], **{k: best[k] for k in TUNED}},
        "data": "held-out mapping frames only (leave-block-out); no query frame is read",
        "n_frames": len(idx),
        "tune_folds": int(base["tune_folds"]),
        "withhold": withhold_summary(trials[0], base) if trials else None,
        "bootstrap": info,
        "command": command,
        "table": rows,
        "base": {k: v for k, v in base.items() if k not in TUNED},
    }
    fold_of = np.zeros(len(idx), np.int64)
    for f, held in enumerate(folds):
        fold_of[held] = f
    frames = []
    for tr in trials:
        t, r = pose_errors(tr.T_wc, seq.poses[idx])
        frames.append(
            pd.DataFrame(
                {
                    "setting": tr.name,
                    "timestamp": np.round(seq.timestamps[idx], 6),
                    "fold": fold_of,
                    "t_m": t,
                    "r_deg": r,
                    "confidence": tr.confidence,
                    "withhold_deg": tr.withhold_deg,
                    "n_withheld": tr.n_withheld,
                    "cpu_s": tr.cpu_s,
                    "wall_s": tr.wall_s,
                }
            )
        )
    table = pd.DataFrame([{k: (str(v) if isinstance(v, list) else v) for k, v in r.items()} for r in rows])
    with atomic_dir(out) as tmp:
        table.to_csv(tmp / "tune.csv", index=False, float_format="%.6f")
        pd.concat(frames).to_csv(tmp / "frames.csv", index=False, float_format="%.6f")
        with open(tmp / "choice.json", "w") as fh:
            json.dump(_plain(choice), fh, indent=2)
            fh.write("\n")
    return choice


def tune(map_dir, out, block: dict | None = None, grid=None, threads: int = 1, checks=None, command=None) -> dict:
    """The study on the TUM folder `map_dir` (with poses), its files in `out`; returns the choice (`choice.json`)."""
    from ..schema import complete
    from .retrieval import frame_colours
    from .run import read_depths, read_frames

    base = complete(block, "scan")
    setting_blocks(base, grid)  # a bad grid stops before any frame is read
    seq, has_gt = read_frames(map_dir, "mapping")
    if not has_gt:
        raise SynthlocError(f"{map_dir}: mapping folder has no groundtruth.txt (the map is fused from its poses)")
    fold_blocks(len(seq), base["tune_folds"])
    depths = read_depths(seq, checks, f"mapping folder {map_dir}")
    idx = np.arange(len(seq))
    for _, b in setting_blocks(base, grid):  # orb_bow needs every frame's colour: say so before the study starts
        frame_colours(seq, idx, b, f"mapping folder {map_dir}")
    trials, folds = study(seq, idx, base, grid, threads, depths)
    rows, info = score(trials, seq, idx, folds, base)
    return write_outputs(out, rows, info, trials, seq, idx, folds, base, command)
