"""Report section: bring your scan (issue 23). Per `scans:` entry, how well its query depth frames relocalised in
the scan fused from its mapping frames: refined and coarse errors with moving-block intervals, the baseline (ICP
from the top-1 retrieved mapping pose alone) beside them with the chain's paired gain over it, the share the
mapping-frame threshold accepts and how many of those are right, what the capture covers, and the figures."""

from __future__ import annotations

from pathlib import Path

from .common import Doc, Inputs, md_table, read_json


def threshold_evidence(th: dict) -> str:
    """What the refusal threshold rests on, from summary.json's `threshold` block: the mapping frames, the
    impostors and which rule set it."""
    text = f"chosen on {th.get('n_frames')} mapping frames"
    if th.get("n_impostors"):
        text += (
            f" and {th['n_impostors']} impostor relocalisations of them with their own neighbourhood withheld "
            f"({th.get('n_wrong')} wrong answers in all, {100 * _num(th.get('wrong_accepted')):.0f} % of them "
            f"accepted; set by the {str(th.get('set_by', 'precision')).replace('_', '-')} rule; the impostor design "
            "was added after the default scan's query confidences were seen, its value is computed on mapping "
            "frames alone)"
        )
    return text


def _iv(e: dict | None, scale: float = 1.0, unit: str = "", digits: int = 1) -> str:
    """'1.6 cm [1.3, 3.2]' from a {point, low, high} estimate (the point alone without an interval)."""
    if not e or e.get("point") is None:
        return "n/a"
    p = f"{scale * e['point']:.{digits}f}{unit}"
    if e.get("low") is None or e.get("high") is None:
        return p + " (no interval)"
    return f"{p} [{scale * e['low']:.{digits}f}, {scale * e['high']:.{digits}f}]"


BASELINE_LABELS = {
    "nearest_icp": "baseline: ICP from the top-1 retrieved mapping pose alone",
    "real_only": "baseline: the chain over the real mapping frames only (no synthetic views)",
    "with_views": "alternative: the chain with synthetic views added to the database",
    "posenet": "baseline: PoseNet alone (trained on the scan's renders, unrefined)",
    "with_posenet": "alternative: the chain with PoseNet's pose as one more candidate",
}
ALTERNATIVES = ("with_views", "with_posenet")  # methods that add to the chain rather than replace it


def scan_rows(ev: dict, baselines: dict | None = None) -> list[dict]:
    """The evaluation's refined and coarse rows and a row per baseline (summary.json `baselines`), as the report's
    table shows them."""
    rows = []
    measured = [
        ("refined (ICP against the fused mesh)", ev.get("refined")),
        ("coarse (ranked retrieval)", ev.get("coarse")),
    ]
    measured += [(BASELINE_LABELS.get(k, f"baseline {k}"), v.get("measures")) for k, v in (baselines or {}).items()]
    for label, r in measured:
        r = r or {}
        rows.append(
            {
                "pose": label,
                "median translation": _iv(r.get("median_t_m"), 100, " cm"),
                "median rotation": _iv(r.get("median_r_deg"), 1, " deg", 2),
                "within 5 cm / 5 deg": _iv(r.get("within_5cm_5deg"), 100, " %", 0),
                "within 10 cm / 10 deg": _iv(r.get("within_10cm_10deg"), 100, " %", 0),
            }
        )
    return rows


def _num(x) -> float:
    """A summary's number, NaN for a missing one (None: no interval, or no accepted query to share out; 0 stays 0)."""
    return float("nan") if x is None else float(x)


def _pts(x) -> str:
    return "n/a" if x is None else f"{100 * x:+.0f}"


def baseline_sentence(name: str, base: dict) -> str:
    """The full chain against one baseline, paired per query: the difference in share within 5 cm / 5 deg and in
    median translation error with their intervals, and plainly whether the chain beats it (share interval above
    0)."""
    d = base.get("full_chain_minus_baseline") or {}
    share, med = d.get("within_5cm_5deg") or {}, d.get("median_t_m") or {}
    v = base.get("verdict")
    plain = {
        "full chain better": "the full chain beats it (the interval lies above 0)",
        "baseline better": f"the {'alternative' if name in ALTERNATIVES else 'baseline'} beats the full chain (the "
        "interval lies below 0)",
        "not shown either way": "the full chain is not shown to beat it (the interval reaches 0)",
    }.get(v, "no interval, so neither is shown to beat the other")
    label = BASELINE_LABELS.get(name, f"baseline {name}")
    same = {
        "real_only": "the same queries, ranking, ICP and map, retrieval over the real frames alone",
        "with_views": "the same queries, ranking, ICP and map, retrieval over the real frames and the views",
        "posenet": "the same queries and map; PoseNet's pose, no retrieval, no ICP",
        "with_posenet": "the same queries, ranking, ICP and map, PoseNet's pose added as a candidate",
    }.get(name, "the same queries, the same retrieval, the same ICP and map")
    return (
        f"Full chain minus {label} ({same}; paired on the same bootstrap draws): share within 5 cm / 5 deg "
        f"{_pts(share.get('diff'))} points "
        f"[{_pts(share.get('low'))}, {_pts(share.get('high'))}], median translation error "
        f"{_iv({'point': med.get('diff'), 'low': med.get('low'), 'high': med.get('high')}, 100, ' cm')}: "
        f"{plain}. It cost {base.get('wall_s') or float('nan'):.1f} s of wall time in all."
    )


def views_text(v: dict) -> str:
    """What the synthetic views are, from the `scan.views` block."""
    return (
        f"{v['per_frame']} synthetic views a mapping frame (depth rendered from the mesh at poses perturbed from the "
        f"mapping poses, {v['translation_sigma']} m and +-{v['yaw_range']} deg of turn, where the mapping frames saw "
        "free space, through the Kinect noise model)"
    )


def tuned_sentence(block: dict) -> str:
    """Where the retrieval and ranking settings come from: the defaults were chosen on the default scan's mapping
    frames by leave-block-out (`synthloc scan-tune`), never on queries; keys this run sets otherwise are named."""
    from ..scan.tune import TUNED
    from ..schema import complete

    defaults = complete({}, "scan")
    own = [k for k in TUNED if k in block and block[k] != defaults[k]]
    text = (
        f"The retrieval and ranking defaults ({', '.join(TUNED)}) were chosen on the default scan's mapping frames "
        "alone (redkitchen frames 0-490), by leave-block-out over three blocks of consecutive mapping frames, each "
        "held-out frame with the mapping frames turned less than a drawn 3-65 deg from it withheld from retrieval (a "
        "later pass's turn, the proxy, added after the default scan's queries had shown views helping; its range is "
        "issue 23's description of a later pass), and a rule fixed beforehand, never on query frames: "
        "`synthloc scan-tune results/scans/<scan>/map --out DIR` shows it (config/README.md, 'Bring your scan', "
        "has the table)."
    )
    if own:
        text += f" This run sets {', '.join(own)} itself (not chosen by that study)."
    return text


def section_scans(doc: Doc, inp: Inputs, config: dict) -> None:
    if not inp.scans:
        return
    from ..schema import complete

    b = complete(config["scan"], "scan")
    v = b["views"]
    doc.h(2, "Bring your scan: real depth frames relocalised in a scanned room")
    doc.add(
        "Each scan's mapping frames are fused (TSDF) into a mesh in the world frame of their own poses; each query "
        "depth frame takes coarse candidates by retrieval over the real mapping frames"
        + (f" and {views_text(v)}" if v["enabled"] else "")
        + f" ({b.get('descriptor')}, each also turned by {b.get('candidate_yaws')} deg about the camera's vertical), "
        "ranked by how well its depth agrees with the mesh rendered there, the best refined by multi-scale "
        "point-to-plane ICP (small_gicp). Confidence: the share of the query's points within "
        f"{b.get('inlier_distance')} m of the mesh after ICP; the refusal threshold is chosen on the mapping "
        "frames alone (leave-block-out), never on the queries. Intervals: 95 % moving-block bootstrap over "
        f"blocks of {b.get('block_s')} s of consecutive queries. The learned depth net's retrieval (`scan.descriptor: "
        "depth_net`) is an option that synthloc scan-tune compares on the mapping frames; PoseNet's pose as one more "
        "candidate is compared beside the chain (no mapping-frame study chose it into the chain). "
        + (
            "The baselines beside it are the ones a sceptic asks for: ICP from the single top-1 retrieved mapping "
            "frame's pose (no turns, no ranking by rendered depth)"
            + (
                ", and the same chain over the real mapping frames only (do the rendered views earn their place?)"
                if v["enabled"]
                else f", and the same chain with {views_text(v)} added to its database (the views were not chosen "
                "on the mapping frames; do they earn their place on the queries?)"
            )
            + ", each paired per query. "
            if b["baselines"]
            else ""
        )
        + tuned_sentence(b),
        "",
    )
    for k, name in enumerate(inp.scans):
        run = Path(inp.scan_runs[k]) if k < len(inp.scan_runs) else None
        s = read_json(str(run / "summary.json")) if run else {}
        cap = read_json(str(run / "capture.json")) if run else {}
        doc.h(3, f"Scan {name}")
        if not s:
            doc.add(f"No summary ({run}/summary.json missing).", "")
            continue
        th = s.get("threshold", {})
        ev = s.get("evaluation")
        if ev:
            doc.add(f"{ev.get('n_queries')} queries with ground truth:", "")
            doc.add(*md_table(_frame(scan_rows(ev, s.get("baselines")))), "")
            d = (ev.get("refined_minus_coarse") or {}).get("within_5cm_5deg") or {}
            at = ev.get("at_threshold") or {}
            doc.add(
                f"Refined minus coarse, share within 5 cm / 5 deg: {100 * _num(d.get('diff')):+.0f} points "
                f"[{100 * _num(d.get('low')):+.0f}, {100 * _num(d.get('high')):+.0f}] "
                f"({'decided' if d.get('decided') else 'not decided'} at two Monte Carlo errors). At the threshold "
                f"{th.get('threshold', float('nan')):.3f} ({threshold_evidence(th)}) "
                f"{at.get('n_accepted')} queries are accepted ({100 * at.get('share_accepted', float('nan')):.0f} %),"
                f" {100 * _num(at.get('accepted_within_10cm_10deg')):.0f} % of them within 10 cm / 10 deg "
                f"(the threshold was chosen for {100 * float(b.get('threshold_precision', float('nan'))):.0f} % of "
                f"the mapping frames' accepted answers right and at most "
                f"{100 * float(b.get('threshold_false_accept', float('nan'))):.0f} % of their wrong ones accepted).",
                "",
            )
            for bname, base in (s.get("baselines") or {}).items():  # `name` stays the scan's (figure labels)
                if base.get("full_chain_minus_baseline"):
                    doc.add(baseline_sentence(bname, base), "")
        else:
            doc.add(
                f"The queries have no ground truth: predictions and confidences only (threshold "
                f"{th.get('threshold', float('nan')):.3f}, {threshold_evidence(th)}).",
                "",
            )
        if cap:
            doc.add(
                f"Capture: {cap.get('mapping_frames')} mapping frames over {cap.get('mapping_path_m', 0):.1f} m of "
                f"camera path saw {cap.get('observed_free_m3') or float('nan'):.1f} m3 free; the mesh has "
                f"{cap.get('mesh_area_m2', 0):.1f} m2 of surface and {cap.get('mesh_boundary_m', 0):.0f} m of hole "
                f"and rim edges; {100 * cap.get('refit_share', float('nan')):.0f} % of the mapping frames re-fit "
                f"it within {100 * cap.get('refit_within_m', 0):.0f} cm at their own pose (median "
                f"{100 * cap.get('refit_median_m', float('nan')):.1f} cm). Each query's distance from its predicted "
                f"camera to the nearest mapping camera is in `{doc.rel(str(run / 'predictions.csv'))}` "
                "(`predicted_nearest_mapping_m`): far from the path means outside the mapped area.",
                "",
            )
        if k < len(inp.scan_tops):
            doc.img(inp.scan_tops[k], f"scan {name}: top-down view, queries coloured by error", 560)
            doc.add("")
        if k < len(inp.scan_cdfs):
            doc.img(inp.scan_cdfs[k], f"scan {name}: error CDF, refined and coarse", 560)
            doc.add("")
        doc.add(
            # paths, not links: the files sit in the rule's output folder, which the HTML report does not hold
            f"Predictions (TUM, in the poses' own world frame, refused queries included): "
            f"`{doc.rel(str(run / 'predictions.txt'))}`; accepted only: `{doc.rel(str(run / 'relocalised.txt'))}`.",
            "",
        )


def _frame(rows):
    import pandas as pd

    return pd.DataFrame(rows)
