"""Benchmark: which descriptor retrieves a useful candidate for a scan's queries (no ICP, no ranking)?

For each query of QUERY (with ground truth) and each descriptor, the top-k database frames of MAP's scan are
retrieved (`synthloc.scan.retrieval`), and the query counts as found when one of them lies within 0.25 m and
30 deg of the query's true pose (fixed before any run: a start the chain's +-60 deg turns and ICP pull in). The
share found (recall@k) gets a 95 % moving-block interval over blocks of `scan.block_s` seconds of queries, and
every descriptor is paired against the reference (the default descriptor) on the same draws. Descriptors:
the depth thumbnail (the default), the masked thumbnail, ORB-BoW on the real colour (its words learnt on MAP),
and any depth nets given (`--net NAME=PATH`: the project's trained net, its init.pt, a `synthloc scan-finetune`
model). Databases: the real mapping frames, and (`--views`) the real frames with the default synthetic views
(ORB-BoW then skipped: views have no colour). Also the CPU time to describe a frame.

    .venv/bin/python bench/bench_scan_retrieval.py MAP QUERY --net trained=results/models/siamese/depth/model.pt \
        --net finetuned=/tmp/ft/model.pt [--k 10] [--views]

MAP and QUERY are TUM folders (`bench/bench_scan.py` writes the shared redkitchen halves to /tmp/scan-bench/).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

FOUND_M, FOUND_DEG = 0.25, 30.0


def found(idx: np.ndarray, db_poses: np.ndarray, true: np.ndarray) -> bool:
    """Whether any retrieved database pose lies within FOUND_M and FOUND_DEG of the query's true pose."""
    from synthloc.scan.evaluate import pose_errors

    t, r = pose_errors(db_poses[idx], np.repeat(true[None], len(idx), axis=0))
    return bool(((t <= FOUND_M) & (r <= FOUND_DEG)).any())


def main() -> None:
    from synthloc.blockboot import FrameBootstrap, paired_difference, percentile_interval
    from synthloc.scan.retrieval import database_from_frames, describe_block, frame_colours, top_k
    from synthloc.scan.run import read_depths, read_frames
    from synthloc.scan.scanmap import fuse_mesh
    from synthloc.scan.views import view_database
    from synthloc.schema import complete

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("map")
    ap.add_argument("query")
    ap.add_argument("--net", action="append", default=[], help="NAME=PATH of a depth net (repeatable)")
    ap.add_argument("--k", type=int, default=10)
    ap.add_argument("--views", action="store_true", help="also the database with the default synthetic views")
    ap.add_argument("--n-bootstrap", type=int, default=2000)
    args = ap.parse_args()

    base = complete({}, "scan")
    mseq, _ = read_frames(args.map, "mapping")
    qseq, has_gt = read_frames(args.query, "query")
    if not has_gt:
        raise SystemExit(f"{args.query}: the bench needs the queries' ground truth")
    md, qd = read_depths(mseq, None, args.map), read_depths(qseq, None, args.query)
    methods = {"depth_thumbnail": {"descriptor": "depth_thumbnail"}, "depth_masked": {"descriptor": "depth_masked"}}
    methods["orb_bow"] = {"descriptor": "orb_bow"}
    for spec in args.net:
        name, path = spec.split("=", 1)
        methods[f"net:{name}"] = {"descriptor": "depth_net", "net": path}
    free, V, F = None, None, None
    if args.views:
        stats: dict = {}
        V, F = fuse_mesh(md, mseq.intrinsics, mseq.poses, base, stats)
        free = stats["free_space"]
    boot = FrameBootstrap.from_timestamps(qseq.timestamps, float(base["block_s"]), args.n_bootstrap, 0)
    M = boot.M.astype(np.float64)
    rows = []
    for db_kind in ["real"] + (["real+views"] if args.views else []):
        hits = {}
        for name, over in methods.items():
            if db_kind != "real" and over["descriptor"] == "orb_bow":
                continue
            b = complete({**base, **over, "views": {"enabled": db_kind != "real"}}, "scan")
            cols = frame_colours(mseq, np.arange(len(mseq)), b, args.map)
            db = database_from_frames(md, mseq.intrinsics, mseq.poses, mseq.timestamps, b, cols)
            if db_kind != "real":
                db = db.extend(view_database(V, F, mseq.intrinsics, mseq.poses, mseq.timestamps, free, b)[0])
            qcol = frame_colours(qseq, np.arange(len(qseq)), b, args.query) or [None] * len(qseq)
            c0 = time.process_time()
            q = [describe_block(d, qseq.intrinsics, b, qcol[i], db.vocabulary) for i, d in enumerate(qd)]
            cpu = (time.process_time() - c0) / len(qd)
            ok = np.array(
                [found(top_k(db, x, args.k, b["descriptor"]), db.poses, qseq.poses[i]) for i, x in enumerate(q)]
            )
            hits[name] = ok.astype(np.float64)
            rows.append((db_kind, name, len(db), ok.mean(), *percentile_interval(M @ hits[name] / M.sum(1)), cpu))
        ref = hits["depth_thumbnail"]
        for name, h in hits.items():
            d = paired_difference(h.mean(), M @ h / M.sum(1), ref.mean(), M @ ref / M.sum(1))
            rows.append((db_kind, f"{name} - depth_thumbnail", len(h), d["diff"], d["low"], d["high"], float("nan")))
    print(
        f"recall@{args.k}: a database frame within {FOUND_M} m / {FOUND_DEG:g} deg of the query among the top {args.k}"
    )
    print(f"{'database':11s} {'descriptor':34s} {'n':>4s} {'recall':>7s} {'95 % interval':>18s} {'CPU s/frame':>11s}")
    for db_kind, name, n, p, lo, hi, cpu in rows:
        print(f"{db_kind:11s} {name:34s} {n:4d} {100 * p:+7.1f} [{100 * lo:+6.1f}, {100 * hi:+6.1f}] {cpu:11.3f}")


if __name__ == "__main__":
    main()
