"""`synthloc scan MAP QUERY --out DIR`: relocalise a folder of real depth frames in a scan of the same room;
`synthloc scan-tune MAP --out DIR`: choose its retrieval and ranking settings on the mapping frames alone."""

from __future__ import annotations

import argparse

from .options import add_block, add_common, read_block

SCAN_HELP = """\
Bring your scan: fuse the mapping frames into a mesh (TSDF), then relocalise every query depth frame in it:
coarse candidates by retrieval (a learning-free depth thumbnail) over the mapping frames and synthetic views
(--views: depth rendered from the mesh at poses perturbed from the mapping poses, in observed free space, through
the Kinect noise model), ranked by how well the query's depth agrees with the mesh rendered at each, the best
refined by multi-scale point-to-plane ICP (small_gicp), kept by inlier fraction and residual. The confidence is
the inlier fraction of the final fit; a query below the threshold, chosen on the mapping frames alone
(leave-block-out, each frame also relocalised with its neighbourhood withheld so that wrong answers are refused),
is listed as not relocalised. Beside the chain (unless --no-baselines) run the baselines a sceptic asks for: ICP
from the top-1 retrieved mapping frame's pose alone (no turns, no ranking), the chain with views added (or, with
views, over the real mapping frames only), and a PoseNet trained on the mapping frames and renders (--posenet),
alone and as one more candidate; each compared paired per query.

input:  MAP, a TUM folder with poses (depth/, depth.txt, groundtruth.txt, camera.yaml; e.g. `synthloc import`);
        QUERY, a TUM folder of depth frames, with or without groundtruth.txt (without: no errors, predictions only).
output: DIR/predictions.txt (TUM, every query, refused ones included, in MAP's world frame), relocalised.txt (the
        accepted ones), coarse.txt, predictions.csv (status, confidence, fit; errors with ground truth),
        summary.json (threshold, medians and shares within 5 cm / 5 deg and 10 cm / 10 deg with block-bootstrap
        intervals, coarse against refined, wall time per stage), confidence_curve.csv (with ground truth);
        baseline_nearest_icp.txt, baseline_with_views.txt or baseline_real_only.txt, baseline_posenet.txt and
        baseline_with_posenet.txt (TUM, the baselines' poses), their columns in
        predictions.csv and summary.json `baselines` (measures, full chain minus baseline with paired intervals,
        the verdict); summary.json `views` (views rendered, dropped, queries whose winning candidate was a view).
"""


def register(sub) -> None:
    """Add the scan and scan-tune subcommands."""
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
    register_tune(sub)
    register_finetune(sub)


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
        labels = {
            "nearest_icp": "ICP from the top-1 retrieved pose",
            "real_only": "real mapping frames only",
            "posenet": "PoseNet alone",
        }
        for name, label in labels.items():
            base = ev.get("baselines", {}).get(name)
            if base:
                d, share = base["full_chain_minus_baseline"]["within_5cm_5deg"], base["measures"]["within_5cm_5deg"]
                line += (
                    f"; baseline ({label}) {100 * share['point']:.0f} %, chain minus baseline "
                    f"{100 * d['diff']:+.0f} points ({base['verdict']})"
                )
    print(line)


TUNE_HELP = """\
Choose the scan's retrieval and ranking settings (candidate_yaws, candidates, refine_top, agreement_tau,
render_stride, query_stride, descriptor, views) on the mapping frames alone, never on queries: the mapping
frames are cut into --tune-folds blocks of consecutive frames, each block is relocalised against the map fused
from the others, once per grid setting (each held-out frame with the mapping frames turned less than an angle
drawn from --tune-withhold-deg withheld from retrieval, with their views: a later pass's turn), and each setting
is scored by the share of held-out frames within 5 cm / 5 deg of their own poses (moving-block bootstrap
interval), its median errors and its CPU time a frame. The
rule: the cheapest setting whose paired difference in share to the best has an interval reaching 0
(`synthloc.scan.tune`).

input:  MAP, a TUM folder with poses (depth/, depth.txt, groundtruth.txt, camera.yaml; e.g. `synthloc import`).
        --grid: a YAML file or YAML text, a list of settings, each a mapping of some of the eight keys above and an
        optional name (other keys: the scan options below); default: the study grid of `synthloc.scan.tune.GRID`.
output: DIR/tune.csv (one row per setting: its values, shares with intervals, paired difference to the best,
        medians, CPU and wall s a frame, best, chosen), DIR/choice.json (the rule, the chosen and best settings,
        folds, the withholding, bootstrap, the command), DIR/frames.csv (per setting and mapping frame: fold, errors,
        confidence, the angle drawn and the frames withheld).
"""


def register_tune(sub) -> None:
    """Add the scan-tune subcommand."""
    p = sub.add_parser(
        "scan-tune",
        help="choose the scan's retrieval and ranking settings on the mapping frames (leave-block-out)",
        description=TUNE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("map", metavar="MAP", help="the mapping TUM folder (with poses)")
    p.add_argument("--out", required=True, help="the output folder")
    p.add_argument("--grid", metavar="FILE|YAML", help="the settings to compare (default: the study grid)")
    add_block(p, "scan")
    add_common(p)
    p.set_defaults(run=run_tune)


def run_tune(args) -> None:
    """`synthloc scan-tune`: `synthloc.scan.tune.tune` with the scan block from the options."""
    import shlex

    from ..scan.tune import SHARE, tune
    from .options import given

    block = read_block(args, "scan")
    opts = [x for k, v in sorted(given(args, "scan").items()) for x in (f"--{k.replace('_', '-')}", str(v))]
    cmd = ["synthloc", "scan-tune", str(args.map), "--out", str(args.out), *opts]
    if args.grid:
        cmd += ["--grid", str(args.grid)]
    choice = tune(args.map, args.out, block, args.grid, threads=args.threads, command=shlex.join(cmd))
    rows = {r["setting"]: r for r in choice["table"]}
    c, b = rows[choice["chosen"]["setting"]], rows[choice["best"]["setting"]]
    print(
        f"{args.out}: {len(rows)} settings on {choice['n_frames']} mapping frames ({choice['tune_folds']} folds); "
        f"chosen {c['setting']} ({100 * c[SHARE]:.0f} % within 5 cm / 5 deg, {c['cpu_s_per_frame']:.2f} s CPU a "
        f"frame), best {b['setting']} ({100 * b[SHARE]:.0f} %)"
    )


FINETUNE_HELP = """\
Fine-tune the project's Siamese depth net on this scan: synthetic views rendered from the mesh fused from MAP,
around its mapping path (in observed free space, Kinect noise), labelled by their 3D point overlap, trained in
balanced pairs from the given net's weights (--finetune '{iterations: 300, lr: 0.001, ...}'); validated on the
real mapping frames' own pairs, which it never trains on (ROC-AUC of the given net and of the fine-tuned one).
Use the result as `synthloc scan MAP QUERY --descriptor depth_net --net DIR/model.pt`.

input:  MAP, a TUM folder with poses; --net, a train_siamese depth model.pt (e.g.
        results/models/siamese/depth/model.pt).
output: DIR/model.pt (the fine-tuned net), DIR/train_log.csv (losses and validation AUC), DIR/finetune.json
        (views, pairs, the validation AUC before and after, timings).
"""


def register_finetune(sub) -> None:
    """Add the scan-finetune subcommand."""
    p = sub.add_parser(
        "scan-finetune",
        help="fine-tune the depth net on renders of a scan (validated on its real mapping frames)",
        description=FINETUNE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("map", metavar="MAP", help="the mapping TUM folder (with poses)")
    p.add_argument("--out", required=True, help="the output folder")
    add_block(p, "scan")
    add_common(p)
    p.set_defaults(run=run_finetune)


def run_finetune(args) -> None:
    """`synthloc scan-finetune`: `synthloc.scan.finetune.finetune_folder` with the scan block from the options."""
    from ..scan.finetune import finetune_folder
    from ..utils import SynthlocError

    block = read_block(args, "scan")
    if not block.get("net"):
        raise SynthlocError(
            "scan-finetune: --net (config key scan.net): the depth net model.pt to start from is needed"
        )
    info = finetune_folder(args.map, block["net"], args.out, block, threads=args.threads)
    print(
        f"{args.out}: {info['views']} views, {info['train_pairs']} training pairs, {info['iterations']} iterations; "
        f"validation ROC-AUC on {info['val_pairs']} real mapping pairs {info['val_auc_base']:.3f} (given net) -> "
        f"{info['val_auc_finetuned']:.3f} (fine-tuned)"
    )
