"""`synthloc scan MAP QUERY --out DIR`: relocalise a folder of real depth frames in a scan of the same room."""

from __future__ import annotations

import argparse

from .options import add_block, add_common, read_block

SCAN_HELP = """\
Bring your scan: fuse the mapping frames into a mesh (TSDF), then relocalise every query depth frame in it:
coarse candidates by retrieval over the mapping frames (a learning-free depth or HHA thumbnail), ranked by how
well the query's depth agrees with the mesh rendered at each, the best refined by multi-scale point-to-plane ICP
(small_gicp), kept by inlier fraction and residual. The confidence is the inlier fraction of the final fit; a
query below the threshold, chosen on the mapping frames alone (leave-block-out), is listed as not relocalised.

input:  MAP, a TUM folder with poses (depth/, depth.txt, groundtruth.txt, camera.yaml; e.g. `synthloc import`);
        QUERY, a TUM folder of depth frames, with or without groundtruth.txt (without: no errors, predictions only).
output: DIR/predictions.txt (TUM, every query, refused ones included, in MAP's world frame), relocalised.txt (the
        accepted ones), coarse.txt, predictions.csv (status, confidence, fit; errors with ground truth),
        summary.json (threshold, medians and shares within 5 cm / 5 deg and 10 cm / 10 deg with block-bootstrap
        intervals, coarse against refined, wall time per stage), confidence_curve.csv (with ground truth).
"""


def register(sub) -> None:
    """Add the scan subcommand."""
    p = sub.add_parser(
        "scan",
        help="relocalise real depth frames in a scan (fusion, retrieval, ICP)",
        description=SCAN_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("map", metavar="MAP", help="the mapping TUM folder (with poses)")
    p.add_argument("query", metavar="QUERY", help="the query TUM folder (poses optional)")
    p.add_argument("--out", required=True, help="the output folder")
    add_block(p, "scan")
    add_common(p)
    p.set_defaults(run=run_scan)


def run_scan(args) -> None:
    """`synthloc scan`: `synthloc.scan.run.run_scan` with the scan and checks blocks from the options."""
    from ..scan.run import run_scan as run

    block = read_block(args, "scan")
    out = run(args.map, args.query, args.out, block, threads=args.threads)
    th, ev = out["threshold"], out["evaluation"]
    n = len(out["results"])
    acc = sum(r.confidence >= th.value for r in out["results"])
    line = f"{args.out}: {acc} of {n} queries relocalised (threshold {th.value:.3f})"
    if ev is not None:
        r = ev["refined"]
        line += (
            f"; median {100 * r['median_t_m']['point']:.1f} cm / {r['median_r_deg']['point']:.2f} deg, "
            f"{100 * r['within_5cm_5deg']['point']:.0f} % within 5 cm / 5 deg"
        )
    print(line)
