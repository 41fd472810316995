"""Benchmark: `synthloc scan` end to end on the shared redkitchen seq-01 as a cross-pass case.

Imports frames 0-490 (the map, 50 frames) and 500-990 (the queries, 50 frames, a later pass of the camera) as two
TUM folders, runs the chain (`synthloc.scan.run.run_scan`: threshold on the mapping frames, map, relocalisation,
evaluation) and prints the wall time of every stage and the measures with their intervals.

    nice .venv/bin/python bench/bench_scan.py [--out /tmp/scan-bench] [--threads 1]

The same from the command line, once the two folders exist: `synthloc scan OUT/map OUT/query --out OUT/result`.

`--wrong-room K` also relocalises every K-th frame of the shared ICL-NUIM office (kt0, every 10th frame) against
the kitchen map, a query set from another room (issue 23: >= 90 % must come back "not relocalised"), and prints
the share refused and their confidences beside the threshold.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = (ROOT / ".." / "shared" / "data").resolve()


def import_halves(out: Path) -> tuple[Path, Path]:
    """The map (frame numbers < 500) and query (>= 500) halves of the shared seq-01 as TUM folders."""
    from synthloc.fusion.stage import frame_numbers, select
    from synthloc.io.datasets import import_sequence, read_dataset

    seq = read_dataset("7scenes", DATA / "7scenes" / "redkitchen" / "seq-01")
    k = frame_numbers(seq)
    for name, keep in (("map", k < 500), ("query", k >= 500)):
        idx = np.flatnonzero(keep)
        import_sequence(
            select(seq, idx, seq.poses[idx], seq.gravity), out / name, 1, source="redkitchen seq-01", format="7scenes"
        )
    return out / "map", out / "query"


def import_other_room(out: Path, every: int) -> Path:
    """Every `every`-th frame of the shared ICL-NUIM office as a TUM folder: queries from another room."""
    from synthloc.io.datasets import import_sequence, read_dataset

    seq = read_dataset("icl_nuim", DATA / "icl_nuim" / "office_kt0_every10")
    import_sequence(seq, out / "other_room", every, source="icl office kt0", format="icl_nuim")
    return out / "other_room"


def main() -> None:
    from synthloc.scan.run import run_scan

    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="/tmp/scan-bench")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--wrong-room", type=int, default=0, help="every K-th ICL office frame as other-room queries")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    from synthloc.utils import set_threads

    set_threads(args.threads)  # as `synthloc scan --threads` does: torch's default of every core oversubscribes
    out = Path(args.out)
    t0 = time.perf_counter()
    map_dir, query_dir = import_halves(out)
    t_import = time.perf_counter() - t0
    res = run_scan(map_dir, query_dir, out / "result", threads=args.threads)
    print(f"import {t_import:.1f} s; " + "; ".join(f"{k} {v:.2f}" for k, v in res["timing"].items()))
    print(f"total {time.perf_counter() - t0:.1f} s wall")
    ev = res["evaluation"]
    for what in ("refined", "coarse"):
        print(what, json.dumps(ev[what]))
    print("at threshold", json.dumps(ev["at_threshold"]), "threshold evidence", json.dumps(res["threshold"].summary()))
    if args.wrong_room:
        t0 = time.perf_counter()
        other = run_scan(
            map_dir,
            import_other_room(out, args.wrong_room),
            out / "other_result",
            block={"baselines": False},
            threads=args.threads,
        )
        conf = np.array([r.confidence for r in other["results"]])
        th = other["threshold"].value
        print(
            f"another room: {int((conf < th).sum())} of {len(conf)} refused ({(conf < th).mean():.0%}) at "
            f"threshold {th:.3f}; confidences {np.round(np.sort(conf), 3).tolist()}; "
            f"{time.perf_counter() - t0:.0f} s wall"
        )


if __name__ == "__main__":
    main()
