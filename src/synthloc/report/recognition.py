"""Report section 4: place recognition, led by the revisit protocol, with block-bootstrap intervals, the paired
differences against the baselines a sceptic asks for, and wins counted only where an interval excludes 0."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..contracts import revisit_gap
from .common import Doc, Inputs, fmt, md_table, read_csv

HEADLINE = ("best_f1", "average_precision", "recall_at_1")
NAMES = {"best_f1": "best F1", "average_precision": "AP", "recall_at_1": "Recall@1", "recall_at_5": "Recall@5"}


def _cell(v, lo, hi, mark: bool = False) -> str:
    text = fmt(v) if not np.isfinite(lo) else f"{v:.3f} [{lo:.2f}, {hi:.2f}]"
    return f"**{text}**" if mark else text


def wide(fs: pd.DataFrame, metric: str) -> pd.DataFrame:
    """Sequences x methods of 'value [interval]' for one protocol's rows; the best of each row in bold."""
    fs = fs.copy()
    top = fs.groupby("key")[metric].transform("max")
    fs["cell"] = [
        _cell(v, lo, hi, bool(np.isfinite(v) and v == t))
        for v, lo, hi, t in zip(fs[metric], fs[f"{metric}_low"], fs[f"{metric}_high"], top)
    ]
    methods = list(dict.fromkeys(fs["method"]))
    w = fs.pivot_table(index="key", columns="method", values="cell", aggfunc="first", sort=False)[methods]
    base = fs.drop_duplicates("key").set_index("key")
    out = w.reset_index().rename(columns={"key": "sequence"})
    out.insert(1, "kind", [base.loc[k, "kind"] for k in w.index])
    out.insert(2, "role", [base.loc[k, "role"] for k in w.index])
    if metric == "best_f1":
        out.insert(3, "p", [base.loc[k, "positive_rate"] for k in w.index])
        out.insert(4, "floor", [base.loc[k, "floor_f1"] for k in w.index])
    elif metric == "average_precision":
        out.insert(3, "p (= AP of chance)", [base.loc[k, "positive_rate"] for k in w.index])
    return out


def diff_table(diffs: pd.DataFrame, metric: str) -> pd.DataFrame:
    """Sequences x comparisons of 'difference [interval]' for one protocol and measure; a win (the interval
    excludes 0 above by more than two Monte Carlo errors of its bound) is marked +, a loss -, an interval that
    excludes 0 by less '~' (another bootstrap seed could flip it), a sequence that cannot rank methods (floor too
    high) '(not counted)'. The larger Monte Carlo error of the two bounds follows the interval as '+-'."""
    d = diffs[diffs["metric"] == metric].copy()
    if d.empty:
        return pd.DataFrame()

    def cell(r):
        if not np.isfinite(r["low"]):
            return f"{r['diff']:+.3f} (no interval)"
        mark = " +" if r["win"] else (" -" if r["loss"] else (" ~" if r.get("too_close", False) else ""))
        mcs = [x for x in (r.get("low_mc", np.nan), r.get("high_mc", np.nan)) if np.isfinite(x)]
        err = f" +-{max(mcs):.3f}" if mcs else ""
        return f"{r['diff']:+.3f} [{r['low']:+.2f}, {r['high']:+.2f}]{err}{mark}"

    d["cell"] = d.apply(cell, axis=1)
    comps = list(dict.fromkeys(d["comparison"]))
    w = d.pivot_table(index="key", columns="comparison", values="cell", aggfunc="first", sort=False)[comps]
    counted = d.drop_duplicates("key").set_index("key")["counted"]
    out = w.reset_index().rename(columns={"key": "sequence"})
    out.insert(1, "counted", [bool(counted[k]) for k in w.index])
    return out


def summary_table(summary: pd.DataFrame, protocol: str, metric: str) -> pd.DataFrame:
    s = summary[(summary["protocol"] == protocol) & (summary["metric"] == metric)]
    if s.empty:
        return pd.DataFrame()
    return s.assign(**{"wins / sequences": [f"{int(w)} of {int(n)}" for w, n in zip(s["wins"], s["sequences"])]})[
        ["comparison", "group", "wins / sequences", "losses", "too_close", "median_diff", "expected_false_wins"]
    ].rename(
        columns={
            "too_close": "too close to call",
            "median_diff": "median difference",
            "expected_false_wins": "false wins expected by chance",
        }
    )


def section_eval(doc: Doc, inp: Inputs, config: dict) -> dict:
    doc.h(2, "4. Place recognition")
    fs, diffs, summary = read_csv(inp.fscores), read_csv(inp.differences), read_csv(inp.eval_summary)
    if fs is None or fs.empty:
        doc.add("No sequence was evaluated (no evaluation or calibration role, or no Siamese branch).")
        return {}
    gap = revisit_gap.read(inp.revisit_gap) if inp.revisit_gap else None
    e = config["eval"]
    first = fs.iloc[0]
    chosen = gap.chosen_on() if gap else []
    doc.add(
        f"Positives: O >= {e['positive_overlap']:g}. **Revisit protocol** (the headline): only pairs more than "
        f"{first['gap_s']:.2f} s apart, so a match must come from recognising a place the camera comes back to; "
        f"Recall@N is causal (a query searches frames older than it by more than the gap). The gap was chosen "
        f"on the calibration and validation sequences ({', '.join(chosen) or 'none'}; {gap.source if gap else '?'}), "
        f"never on evaluation ones; in camera path it is a median "
        + ", ".join(
            f"{k} {m:.2f} m"
            for k, m in fs.drop_duplicates("key")[["key", "gap_m"]].itertuples(index=False)
            if np.isfinite(m)
        )
        + ". **All-pairs protocol** (the paper's): every pair with |i - j| >= 2, where neighbouring frames are "
        "positives every method gets for free.",
        "",
        f"Intervals: {e['ci']:.0%} moving-block bootstrap over frames ({e['n_bootstrap']} replicates, blocks of "
        f"{first['block_s']:.2f} s; pairs keep their indices and are weighted by how often they occur in the "
        f"resampled sequence, pairs closer than a block counted within blocks; the same draws for every "
        f"method, so differences are paired); a sequence of fewer than {e['min_blocks']} blocks gets none. "
        f"Baselines: Time (-|t_i - t_j|, no image), Depth-untrained (the Siamese net at its "
        f"initialisation, seeded or ImageNet's with siamese.init: imagenet: what training adds), "
        f"HHA-thumbnail and Thumbnail (no learning), ORB-BoW (the "
        f"DBoW2-style loop-closure score of SLAM systems: a baseline users know, not a substitute for PlacesNet)"
        + (
            "; Intensity-ImageNet: EfficientNet-Lite0 with ImageNet weights, a generic pretrained intensity net "
            "that never saw these rooms."
            if "Intensity-ImageNet" in set(fs["method"])
            else "."
        ),
        "",
        "Which data chose the evaluation's defaults: the revisit gap and the bootstrap block length, the "
        "calibration and validation sequences above; everything else was set before any evaluation result was "
        f"seen (positives O >= {e['positive_overlap']:g} from the paper, {e['thresholds']} thresholds, at least "
        f"{e['min_blocks']} blocks and a floor of at most {e['max_floor']:g} for a sequence to count, as the "
        "evaluation's specification asks; ORB-BoW's 500 words / 500 features, HHA-thumbnail 16 x 12 and the "
        "depth plausibility limits a priori). No default was tuned on an evaluation sequence.",
        "",
    )
    out = {"fscores": fs, "differences": diffs, "summary": summary}
    for protocol, title in (("revisit", "Revisit protocol"), ("all_pairs", "All-pairs protocol (the paper's)")):
        p = fs[fs["protocol"] == protocol]
        doc.h(3, f"4.{1 if protocol == 'revisit' else 2} {title}")
        if protocol == "revisit":
            doc.img(inp.fig2, "Best F1 per method, revisit protocol")
        else:
            doc.img(inp.fig2_all, "Best F1 per method, all pairs (the paper's Fig. 2)")
        for metric in HEADLINE if protocol == "revisit" else ("best_f1", "average_precision"):
            doc.add("", f"{NAMES[metric]} [interval] per sequence (best of each row in bold):", "")
            doc.add(*md_table(wide(p, metric)))
        if diffs is not None and not diffs.empty:
            d = diffs[diffs["protocol"] == protocol]
            for metric in ("best_f1", "average_precision"):
                doc.add(
                    "",
                    f"Paired differences of {NAMES[metric]} (method minus baseline [interval] +- the larger Monte "
                    "Carlo error of its bounds over bootstrap seeds; + a win, - a loss: the interval excludes 0 "
                    f"by more than two Monte Carlo errors; ~ it excludes 0 by less, too close to call with "
                    f"{e['n_bootstrap']} replicates; rows not counted have a floor above {e['max_floor']:g} or "
                    "are calibration sequences):",
                    "",
                )
                doc.add(*md_table(diff_table(d, metric)))
        if summary is not None and not summary.empty:
            doc.add(
                "",
                f"Wins across sequences ({NAMES['best_f1']}; synthetic and benchmark / real sequences apart; chance "
                f"alone gives about (1 - {e['ci']:g}) / 2 false wins a sequence with an interval):",
                "",
            )
            doc.add(*md_table(summary_table(summary, protocol, "best_f1")))
    doc.add("", "Best F1 against the revisit gap (the chosen gap dotted, the all-positive floor dashed):", "")
    doc.img(inp.gap_png, "best F1 against the revisit gap")
    doc.add(
        "",
        f"Full tables: {doc.link(inp.fscores)}, {doc.link(inp.differences)}. Precision-recall curves "
        "(revisit protocol):",
        "",
    )
    doc.img(inp.pr_png, "precision-recall curves")
    nets = sorted(set(fs["network"].dropna()))
    out["places"] = any("places" in n.lower() for n in nets)
    if not out["places"]:
        doc.add(
            "",
            f"The intensity descriptor is {', '.join(nets)}, not the Places205 AlexNet (set `intensity.weights` "
            "to a Places file): comparisons with Intensity are not the paper's.",
        )
    head = fs[(fs["protocol"] == "revisit") & (fs["role"] == "evaluation")].drop_duplicates("key")
    for kind, g in head.groupby("kind", sort=False):
        ok = sorted(g.loc[g["counted"].astype(bool), "key"])
        doc.add(
            "",
            f"{kind.capitalize()} sequences that can rank methods (evaluation role, floor <= {e['max_floor']:g}): "
            f"{', '.join(ok) if ok else 'none'}.",
        )
    rankable = fs[(fs["protocol"] == "revisit") & ~fs["counted"].astype(bool) & (fs["role"] == "evaluation")]
    if not rankable.empty:
        doc.add(
            "",
            "Reported but not counted (their all-positive floor is above "
            f"{e['max_floor']:g}, so they cannot rank methods): {', '.join(sorted(set(rankable['key'])))}.",
        )
    return out


COMPARED = (
    "Depth - Time",
    "Depth - Depth-untrained",
    "Intensity - Time",
    "Intensity-ImageNet - Intensity",
)


def verdicts(res: dict) -> list[dict]:
    """The findings the evaluation supports, computed from the paired differences (revisit protocol; best F1 and
    AP; a win needs its block-bootstrap interval to clear 0 by two Monte Carlo errors on a sequence that can rank
    methods), then the paper's claim in its own form (`claim_verdicts`)."""
    d = res.get("differences")
    if d is None or d.empty:
        return []
    counted = d[d["counted"].astype(bool)]
    d = counted[counted["protocol"] == "revisit"]
    groups = d["kind"].eq("procedural synthetic").map({True: "synthetic", False: "benchmark/real"})
    out = []
    for metric in ("best_f1", "average_precision"):
        m = d[d["metric"] == metric]
        # Intensity-ImageNet's rows exist only with descriptors.imagenet (none otherwise: no claim)
        for comp in COMPARED:
            x = m[m["comparison"] == comp]
            for group, g in x.groupby(groups[x.index], sort=False):
                w, n, ci = int(g["win"].sum()), len(g), int(np.isfinite(g["low"]).sum())
                a, b = comp.split(" - ")
                out.append(
                    {
                        "claim": f"{a} beats {b} ({group} sequences, revisit, {NAMES[metric]})",
                        "paper": "not tested in the paper",
                        "this run": f"wins {w} of {n} ({ci} with an interval; losses {int(g['loss'].sum())}; "
                        f"~{ci * 0.025:.2f} wins by chance)",
                        "verdict": "supported" if w > n / 2 else "not supported",
                    }
                )
        for comp in [c for c in dict.fromkeys(m["comparison"]) if c.startswith("Joint-MM") and c.endswith("Intensity")]:
            g = m[m["comparison"] == comp]
            w, n = int(g["win"].sum()), len(g)
            out.append(
                {
                    "claim": f"{comp.split(' - ')[0]} beats Intensity, the RGB Siamese net trained on the same "
                    f"synthetic rooms (joint.intensity: intensity; revisit, {NAMES[metric]}, interval clear of 0)",
                    "paper": "12 of 20, but against a pretrained PlacesNet: not this comparison",
                    "this run": f"{w} of {n} (losses {int(g['loss'].sum())})",
                    "verdict": "supported" if w > n / 2 else "not supported",
                }
            )
    return out + claim_verdicts(counted)


def _count(g: pd.DataFrame) -> str:
    """'wins w of n (synthetic a of b, benchmark/real c of d); losses l; too close to call t' of claim rows."""
    synth = g["kind"].eq("procedural synthetic")
    parts = [
        f"{lab} {int(x['win'].sum())} of {len(x)}"
        for lab, x in (("synthetic", g[synth]), ("benchmark/real", g[~synth]))
        if len(x)
    ]
    return (
        f"wins {int(g['win'].sum())} of {len(g)} ({', '.join(parts)}); losses {int(g['loss'].sum())}; too close to "
        f"call {int(g['too_close'].sum()) if 'too_close' in g else 0}"
    )


def claim_verdicts(counted: pd.DataFrame) -> list[dict]:
    """The paper's claim in its own form, from the rows `claim` of the paired differences (sequences that can rank
    methods): each robust joint model minus Intensity-ImageNet (a pretrained intensity net that never saw the rooms,
    PlacesNet's role), reproduced when it wins on more than half of them, and Depth minus Intensity-ImageNet; in
    the revisit protocol (the headline) and the paper's all pairs, best F1 and AP. A win needs the interval to clear
    0 by two Monte Carlo errors of its bound (blockboot.decided); an interval that clears it by less is too close
    to call, not a win. Without Intensity-ImageNet in the joint model (joint.intensity: intensity) there are none."""
    if "claim" not in counted:
        return []
    c = counted[counted["claim"].astype(bool)]
    out = []
    for protocol, pname in (("revisit", "revisit"), ("all_pairs", "all pairs, the paper's protocol")):
        for metric in ("best_f1", "average_precision"):
            m = c[(c["protocol"] == protocol) & (c["metric"] == metric)]
            for comp in dict.fromkeys(m["comparison"]):
                a = comp.split(" - ")[0]
                if a.startswith("Joint-OLS"):
                    continue
                g = m[m["comparison"] == comp]
                w, n = int(g["win"].sum()), len(g)
                joint = a.startswith("Joint-")
                out.append(
                    {
                        "claim": f"{a} beats Intensity-ImageNet, a pretrained intensity net ("
                        + (
                            "the paper's claim: synthetic depth adds to a generic intensity descriptor; "
                            if joint
                            else ""
                        )
                        + f"{pname}, {NAMES[metric]})",
                        "paper": "12 of 20 (joint vs PlacesNet)" if joint else "not tested in the paper",
                        "this run": _count(g),
                        "verdict": ("reproduced" if w > n / 2 else "not reproduced")
                        if joint
                        else ("supported" if w > n / 2 else "not supported"),
                    }
                )
    return out
