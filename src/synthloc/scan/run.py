"""The chain of `synthloc scan MAP QUERY --out DIR` on two TUM folders: map, threshold, relocalise, evaluate.

1. read the mapping folder (poses needed) and the query folder (poses optional: without `groundtruth.txt` the
   queries get predictions and confidences, no errors); depth is checked for plausibility (`checks`) as at import;
2. the threshold, on the mapping frames only (`threshold.leave_block_out`);
3. the map of all mapping frames (`scanmap.build_map`: TSDF mesh, ICP target, renderer, database of the mapping
   frames and the synthetic views rendered around them, `views`);
4. every query: coarse candidates by retrieval, ranked by rendered-depth agreement, the best refined by ICP, a
   confidence (`candidates.locate`); refused below the threshold;
5. with `baselines` (default on), the baselines a sceptic asks for: ICP from the top-1 retrieved mapping frame's
   pose alone (`candidates.nearest_icp`: no turns, no ranking, the same ICP and map), and the database
   comparison: when the database holds synthetic views (`scan.views`), the same chain over the real mapping
   frames only (`ScanMap.real_only`: do the rendered views earn their place?; the default, since scan-tune chose
   views on the mapping frames), else the same chain with views added (`with_views`), each timed apart from the
   chain; and PoseNet trained on the scan's renders, alone and as one more candidate (`posenet`);
6. the outputs and, with ground truth, the evaluation (`evaluate`; the baseline paired per query against the
   chain), with the wall time of every stage.

Not done yet (issue 23): the depth net fine-tuned on the scan's renders (the `depth_net` descriptor runs the
project's net as trained on synthetic rooms) and ORB-BoW on the real mapping colour as candidate sources.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from ..utils import SynthlocError

log = logging.getLogger(__name__)


OTHER_WHAT = {
    "real_only": "the full chain over the real mapping frames alone (no synthetic views in the database)",
    "with_views": "the full chain with synthetic views added to the database (scan.views, for this comparison)",
    "posenet": "PoseNet alone: trained on the scan's mapping frames and renders, its pose unrefined (scan.posenet)",
    "with_posenet": "the chain's answer or PoseNet's pose turned, ranked and refined as a candidate, the better fit",
}


def with_views(scan_map, mseq, block: dict):
    """The map with synthetic views rendered around all mapping frames added to its database (`views`), for the
    comparison when the chain itself runs without them."""
    from dataclasses import replace

    from .views import view_database

    db, _ = view_database(
        scan_map.vertices,
        scan_map.faces,
        mseq.intrinsics,
        mseq.poses,
        mseq.timestamps,
        scan_map.stats["free_space"],
        block,
    )
    return replace(scan_map, database=scan_map.database.extend(db))


def posenet_comparisons(scan_map, mseq, mdepth, K, qdepth, results, block: dict, timing: dict) -> dict:
    """PoseNet trained on the scan's renders (`posenet`): the baselines `posenet` (its pose alone, unrefined) and
    `with_posenet` (the chain's answer or PoseNet's refined candidate, the better fit), timed into `timing`."""
    from .posenet import ScanPoseNet, alone, refine_candidate

    t0 = time.perf_counter()
    net = ScanPoseNet.train(scan_map, mseq, mdepth, block)
    T = net.predict(qdepth, K)
    t1 = time.perf_counter()
    only = [alone(scan_map, d, K, T[i]) for i, d in enumerate(qdepth)]
    t2 = time.perf_counter()
    better = [refine_candidate(scan_map, d, K, T[i], results[i], block) for i, d in enumerate(qdepth)]
    t3 = time.perf_counter()
    timing.update({f"posenet_{k}": v for k, v in net.timing.items()})
    timing.update(posenet_predict_s=t1 - t0 - sum(net.timing.values()), baseline_with_posenet_s=t3 - t2)
    none = np.full(len(qdepth), np.nan)
    return {
        "posenet": {"what": OTHER_WHAT["posenet"], "fits": only, "mapping_timestamps": none, "wall_s": t2 - t0},
        "with_posenet": {
            "what": OTHER_WHAT["with_posenet"],
            "fits": better,
            "mapping_timestamps": none,
            "wall_s": t3 - t2,
        },
    }


def read_frames(folder: str | Path, what: str):
    """(Sequence, has ground truth) of a TUM folder; without groundtruth.txt the poses are NaN."""
    from ..geometry import read_camera_yaml
    from ..io.sequence import Sequence
    from ..io.tum_folder import read_list, read_sequence

    folder = Path(folder)
    if not folder.is_dir():
        raise SynthlocError(f"{folder}: {what} folder not found")
    if not (folder / "depth.txt").is_file():
        raise SynthlocError(f"{folder}: {what} folder has no depth.txt (a TUM folder of depth frames is needed)")
    if (folder / "groundtruth.txt").is_file():
        return read_sequence(folder, require_rgb=False), True
    if not (folder / "camera.yaml").is_file():
        raise SynthlocError(f"{folder}: {what} folder has no camera.yaml (width, height, fx, fy, cx, cy)")
    K, scale = read_camera_yaml(folder / "camera.yaml")
    t, names = read_list(folder / "depth.txt")
    ok = [(folder / n).is_file() for n in names]
    if not any(ok):
        raise SynthlocError(f"{folder / 'depth.txt'}: none of its {len(names)} depth files exists")
    t = t[np.asarray(ok)]
    paths = [str(folder / n) for n, k in zip(names, ok) if k]
    poses = np.full((len(paths), 4, 4), np.nan)
    return Sequence(folder.name, t, [None] * len(paths), paths, poses, K, scale), False


def read_depths(seq, checks: dict | None, where: str) -> list[np.ndarray]:
    """Every frame's depth (m), with the import's plausibility check (median depth, share of valid pixels)."""
    from ..io.checks import Checks, check_depth, frame_stats

    depths = [seq.depth(i) for i in range(len(seq))]
    stats = np.array([frame_stats(d) for d in depths])
    check_depth(stats[:, 0], stats[:, 1], Checks.from_config(checks), where, seq.depth_scale, "camera.yaml depth_scale")
    return depths


def run_scan(map_dir, query_dir, out, block: dict | None = None, threads: int = 1, checks: dict | None = None) -> dict:
    """Relocalise the query folder's depth frames in the map folder's scan; write `out` (see `evaluate`)."""
    from ..schema import complete
    from .candidates import locate, nearest_icp
    from .capture import capture_report, nearest_mapping
    from .evaluate import evaluate, write_outputs
    from .retrieval import check_descriptor, frame_colours
    from .scanmap import build_map
    from .threshold import leave_block_out

    b = complete(block, "scan")
    check_descriptor(b)
    timing = {}
    t0 = time.perf_counter()
    mseq, has_map_gt = read_frames(map_dir, "mapping")
    if not has_map_gt:
        raise SynthlocError(f"{map_dir}: mapping folder has no groundtruth.txt (the map is fused from its poses)")
    if len(mseq) < 2 * int(b["threshold_folds"]):
        raise SynthlocError(
            f"{map_dir}: {len(mseq)} mapping frames; the map and its threshold (scan.threshold_folds = "
            f"{b['threshold_folds']}) need at least {2 * int(b['threshold_folds'])}"
        )
    qseq, has_gt = read_frames(query_dir, "query")
    mdepth = read_depths(mseq, checks, f"mapping folder {map_dir}")
    qdepth = read_depths(qseq, checks, f"query folder {query_dir}")
    qcol = frame_colours(qseq, np.arange(len(qseq)), b, f"query folder {query_dir}") or [None] * len(qseq)
    timing["read_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    th = leave_block_out(mseq, np.arange(len(mseq)), b, threads, depths=mdepth)
    timing["threshold_s"] = time.perf_counter() - t0

    scan_map = build_map(mseq, np.arange(len(mseq)), b, threads, depths=mdepth).for_camera(qseq.intrinsics)
    timing.update({f"map_{k}": v for k, v in scan_map.timing.items() if k != "read_s"})

    t0 = time.perf_counter()
    views = bool(b["views"]["enabled"]) and bool((scan_map.database.source == "render").any())
    real_map = scan_map.real_only() if views else scan_map
    # the database comparison (issue 23): with views in the chain, the chain over the real frames alone; without,
    # the chain with views added (rendered here for the full map only; the threshold stays the chain's); none for
    # orb_bow, which cannot describe a depth-only view
    comparable = b["baselines"] and (views or b["descriptor"] != "orb_bow")
    other, other_map = (None, None) if not comparable else ("real_only", real_map) if views else ("with_views", None)
    if other == "with_views":
        t1 = time.perf_counter()
        other_map = with_views(scan_map, mseq, b)
        timing["with_views_render_s"] = time.perf_counter() - t1
    n_yaws = len(b["candidate_yaws"])
    results, sources, nearest, base_fits, base_s = [], [], [], [], 0.0
    other_fits, other_nearest, other_s = [], [], 0.0
    for i, d in enumerate(qdepth):
        reloc, idx = locate(scan_map, d, qseq.intrinsics, b, colour=qcol[i])
        results.append(reloc)
        won = reloc.candidate // n_yaws
        sources.append(str(scan_map.database.source[idx[won]]) if won < len(idx) else "extra")
        real_idx = idx
        if other_map is not None:  # the same chain over the other database; timed apart
            t1 = time.perf_counter()
            r_other, o_idx = locate(other_map, d, qseq.intrinsics, b, colour=qcol[i])
            other_fits.append(r_other.fit)
            other_nearest.append(int(o_idx[0]))
            other_s += time.perf_counter() - t1
            real_idx = o_idx if views else idx
        if b["baselines"]:  # ICP from the top-1 retrieved MAPPING frame (of the retrieval over real frames only)
            nearest.append(int(real_idx[0]))
            t1 = time.perf_counter()
            base_fits.append(nearest_icp(real_map, d, qseq.intrinsics, real_idx[0]))
            base_s += time.perf_counter() - t1
        if (i + 1) % 10 == 0 or i + 1 == len(qdepth):
            log.info("relocalised %d/%d queries (%.1f s)", i + 1, len(qdepth), time.perf_counter() - t0)
    timing["relocalise_s"] = time.perf_counter() - t0 - base_s - other_s - timing.get("with_views_render_s", 0.0)
    timing["relocalise_per_query_s"] = timing["relocalise_s"] / len(qdepth)
    baselines = {}
    if b["baselines"]:
        timing["baseline_nearest_icp_s"] = base_s
        timing["baseline_nearest_icp_per_query_s"] = base_s / len(qdepth)
        baselines["nearest_icp"] = {
            "what": "ICP from the pose of the top-1 retrieved mapping frame alone (no turns, no ranking)",
            "fits": base_fits,
            "mapping_timestamps": real_map.database.timestamps[nearest],
            "wall_s": base_s,
        }
    if other is not None:
        timing[f"baseline_{other}_s"] = other_s
        baselines[other] = {
            "what": OTHER_WHAT[other],
            "fits": other_fits,
            "mapping_timestamps": other_map.database.timestamps[other_nearest],
            "wall_s": other_s,
        }

    if b["baselines"] and b["posenet"]["enabled"]:
        baselines.update(posenet_comparisons(scan_map, mseq, mdepth, qseq.intrinsics, qdepth, results, b, timing))

    conf = np.array([r.confidence for r in results])
    evaluation = None
    t0 = time.perf_counter()
    capture = capture_report(scan_map, mdepth, mseq.intrinsics, mseq.poses)
    timing["capture_s"] = time.perf_counter() - t0
    # outside the mapped area? the predicted camera's distance to the mapping path needs no ground truth
    columns = {"predicted_nearest_mapping_m": nearest_mapping(np.stack([r.T_wc[:3, 3] for r in results]), mseq.poses)}
    columns["candidate_source"] = np.array(sources)  # real: a mapping frame's pose won; render: a synthetic view's
    if has_gt:
        columns["nearest_mapping_m"] = nearest_mapping(qseq.poses[:, :3, 3], mseq.poses)
    if has_gt:
        T = np.stack([r.T_wc for r in results])
        Tc = np.stack([r.T_coarse for r in results])
        compared = {
            k: (np.stack([f.T_wc for f in v["fits"]]), np.array([f.inlier_fraction for f in v["fits"]]))
            for k, v in baselines.items()
        }
        evaluation = evaluate(qseq.timestamps, T, Tc, qseq.poses, conf, th.value, b, compared)
    t0 = time.perf_counter()
    extra = {
        "timing": timing,
        "settings": b,
        "columns": columns,
        "capture": capture,
        "mesh": (scan_map.vertices, scan_map.faces),
        "mapping": (mseq.timestamps, mseq.poses),
        "baselines": baselines,
        "views": {
            "enabled": views,
            "comparison": other,
            "n_views": int((scan_map.database.source == "render").sum()),
            "n_real": int((scan_map.database.source == "real").sum()),
            "views_dropped": scan_map.stats.get("views_dropped", 0),
            "queries_won_by_view": int(sum(x == "render" for x in sources)),
        },
    }
    write_outputs(out, qseq.timestamps, results, th, evaluation, extra)
    timing["write_s"] = time.perf_counter() - t0
    return {"threshold": th, "evaluation": evaluation, "timing": timing, "results": results, "baselines": baselines}


def main(conf, inputs, outputs, threads: int = 1) -> dict:
    """Rule relocalise_scan: the scan's `query` frames relocalised in its `map` with the `scan` block `block` (and
    the depth net `net` when the descriptor is depth_net, the vocabulary `bow` for orb_bow), into the folder `run`."""
    block = dict(conf["block"])
    if inputs.get("net"):  # the depth_net descriptor's model: the configured file, the run's depth net, or the
        net = Path(str(inputs.net))  # scan's fine-tuned one (finetune_scan_net's folder)
        block["net"] = str(net / "model.pt" if net.is_dir() else net)
    if inputs.get("bow"):  # the orb_bow descriptor's vocabulary file, when one is configured
        block["bow_vocabulary"] = str(inputs.bow)
    return run_scan(inputs.map, inputs.query, outputs.run, block, threads, dict(conf["checks"]))
