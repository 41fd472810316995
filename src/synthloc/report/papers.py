"""Report sections 6-7: this run against the papers (the findings and their verdicts) and the departures.

`findings` sets the papers' claims beside the numbers the sections computed and judges each (reproduced, not
reproduced, n/a); `departures` lists every way this configuration departs from the papers, and
`declared_departures` adds those the descriptor stage recorded in its meta.yaml files.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import pandas as pd

from .common import Doc, Inputs, md_table, read_csv, read_yaml
from .posenet import findings as posenet_findings
from .recognition import verdicts

# The paper's adjusted R^2 (section 4); the findings below quote these values in their text, this list is not read.
PAPER_R2 = [
    ("D", "0.30", "O ~ D (depth only)"),
    ("I", "0.68", "O ~ I (intensity only)"),
    ("I + D:I", "0.69 (OLS) / 0.70 (MM)", "O ~ I + D:I"),
]


def _r2(comp: pd.DataFrame, model: str, est: str) -> float:
    r = comp[(comp["model"] == model) & (comp["estimator"] == est)]
    return float(r["adj_r2_mean"].iloc[0]) if len(r) else np.nan


def findings(joint_res: dict, eval_res: dict, pn_res: dict) -> list[dict]:
    """The papers' claims, this run's numbers, and whether they agree."""
    out = []

    def add(claim, paper, ours, ok):
        verdict = "n/a" if ok is None else ("reproduced" if ok else "not reproduced")
        out.append({"claim": claim, "paper": paper, "this run": ours, "verdict": verdict})

    comp = joint_res.get("comparison")
    if comp is not None:
        d, i = _r2(comp, "D", "OLS"), _r2(comp, "I", "OLS")
        add(
            "intensity explains overlap better than depth (adj. R^2 of O~I vs O~D)",
            "0.68 vs 0.30",
            f"{i:.2f} vs {d:.2f} (OLS)",
            bool(i > d) if np.isfinite(i + d) else None,
        )
        idi = _r2(comp, "I + D:I", "OLS")
        add(
            "adding D:I to O~I raises adj. R^2",
            "0.69 vs 0.68",
            f"{idi:.2f} vs {i:.2f} (OLS)",
            bool(idi > i) if np.isfinite(idi + i) else None,
        )
        mm = _r2(comp, "I + D:I", "MM")
        plain = comp.set_index(["model", "estimator"]).get("plain_adj_r2_mean")
        if plain is not None and ("I + D:I", "MM") in plain.index and ("I + D:I", "OLS") in plain.index:
            pm, po = float(plain[("I + D:I", "MM")]), float(plain[("I + D:I", "OLS")])
            add(
                "the robust fit of O ~ I + D:I explains at least as much as OLS (the same ordinary adj. R^2 for "
                "both; the paper set MM's robust R^2_w beside OLS's R^2, which measure different things)",
                "0.70 vs 0.69 (R^2_w vs R^2)",
                f"{pm:.2f} vs {po:.2f} (ordinary adj. R^2; MM's own R^2_w {mm:.2f})",
                bool(pm >= po - 1e-9) if np.isfinite(pm + po) else None,
            )
        for model in ("D + I + D:I", "I + D:I"):
            co_all = joint_res["coefficients"]
            sub = co_all[(co_all["model"] == model) & (co_all["estimator"] == "MM")].set_index("term")
            wrong = [t for t in ("D", "I") if t in sub.index and sub.loc[t, "mean"] > 0]
            if wrong:
                add(
                    f"O ~ {model} (MM) predicts less overlap for more alike descriptors: a positive coefficient of "
                    f"{', '.join(wrong)} (a flag, not in the paper: overlap should fall as a distance grows)",
                    "negative D and I",
                    ", ".join(f"{t} {sub.loc[t, 'mean']:+.3f}" for t in ("D", "I", "D:I") if t in sub.index),
                    False,
                )
        co = joint_res["coefficients"]
        full = co[(co["model"] == "D + I + D:I") & (co["estimator"] == "MM")].set_index("term")
        if not full.empty:
            sig = bool(full.loc[["D", "I", "D:I"], "significant"].astype(bool).all())
            add(
                "all terms of O ~ D + I + D:I significant (MM)",
                "all highly significant",
                ", ".join(f"{t}: {'yes' if bool(full.loc[t, 'significant']) else 'no'}" for t in ("D", "I", "D:I")),
                sig,
            )
            neg = bool(full.loc["D", "mean"] < 0 and full.loc["I", "mean"] < 0)
            add(
                "overlap decreases with both distances (D, I coefficients < 0, MM)",
                "yes",
                f"D {full.loc['D', 'mean']:.3f}, I {full.loc['I', 'mean']:.3f}",
                neg,
            )
    ps = joint_res.get("per_sequence")
    if ps is not None and not ps.empty:
        w = ps[(ps["estimator"] == "OLS") & (ps["n_fits"] > 0)].pivot_table(
            index="sequence", columns="model", values="adj_r2_mean", sort=False
        )
        if {"D", "I"} <= set(w.columns):
            w = w[["D", "I"]].dropna()
            k, n = int((w["I"] > w["D"]).sum()), len(w)
            add(
                "intensity explains overlap better than depth on each evaluated sequence refitted alone "
                "(OLS; a diagnostic, not in the paper)",
                "0.68 vs 0.30 on its one calibration sequence",
                f"I > D on {k} of {n}; median {w['I'].median():.2f} vs {w['D'].median():.2f}",
                bool(k > n / 2) if n else None,
            )
    fs = eval_res.get("fscores")
    if fs is not None:
        out.extend(verdicts(eval_res))  # their verdicts say "supported" where the paper did not test the claim
        ev = fs[(fs["role"] == "evaluation") & (fs["protocol"] == "revisit")]
        for model in sorted({m.split("(", 1)[1].rstrip(")") for m in ev["method"] if m.startswith("Joint-")}):
            mm = ev.loc[ev["method"] == f"Joint-MM ({model})", "best_f1"].mean()
            ols = ev.loc[ev["method"] == f"Joint-OLS ({model})", "best_f1"].mean()
            if np.isfinite(mm) and np.isfinite(ols):
                add(
                    f"robust (MM) coefficients of {model} score better than OLS ones (mean best F1, revisit)",
                    "MM good, OLS substantially worse",
                    f"{mm:.3f} vs {ols:.3f}",
                    bool(mm >= ols),
                )
    out.extend(posenet_findings(pn_res))
    return out


def section_findings(doc: Doc, rows: list[dict]) -> None:
    doc.h(2, "6. This run against the papers")
    if not rows:
        doc.add("No comparable numbers in this run.")
        return
    doc.add(*md_table(pd.DataFrame(rows)))
    k = sum(r["verdict"] == "reproduced" for r in rows)
    n = sum(r["verdict"] in ("reproduced", "not reproduced") for r in rows)
    ks = sum(r["verdict"] == "supported" for r in rows)
    ns = sum(r["verdict"] in ("supported", "not supported") for r in rows)
    doc.add(
        "",
        f"{k} of {n} of the papers' findings reproduced in this run; {ks} of {ns} checks against the baselines "
        f"(claims the papers did not test) supported. A small run (the smoke or laptop config) "
        f"is not expected to reproduce the papers' numbers: see the departures below.",
    )


def departures(config: dict, inp: Inputs, nets: Iterable[str]) -> list[str]:
    """Every departure from the papers in this configuration."""
    s, t, d = config["siamese"], config["trajectory"], config["descriptors"]
    places = config["intensity"]["weights"]
    real = set(inp.import_keys)
    n_traj = len([k for k in [*inp.overlap_keys, *inp.other_roles] if k not in real])
    out = [
        "Scenes: procedural bathrooms, living rooms and offices generated by synthloc instead of SceneNet's "
        "meshes [6] (not redistributable here); user meshes can be configured (`scenes[].mesh`).",
        f"Trajectories: {n_traj} in this run of {t['n_poses']} poses each, every "
        f"{t['keep_every']}th kept (paper: 134 trajectories of 3,000 poses, every 10th).",
        f"Siamese AlexNet sized for CPU: input {s['input_size']} px (paper 227), width x{s['width']} "
        f"(paper 1.0), {s['iterations']} iterations (paper 100,000 SGD); optimiser and schedule as the siamese "
        f"stage's training log records.",
        "Intensity descriptor: "
        + (
            f"Places AlexNet fc6 from `{places}`."
            if places
            else "no Places205 weights available, so an AlexNet Siamese net trained on the "
            "synthetic RGB renders is the Intensity method."
        )
        + joint_intensity_departure(config),
        "The joint RGB-D detector of Gupta et al. [5] is not reproduced (no weights); a learning-free baseline "
        "takes its place: 32x24 grey thumbnails, zero-mean and unit-norm, compared by Euclidean distance.",
        (
            "Descriptors are L2-normalised before distances (not stated in the paper)."
            if d["l2_normalise"]
            else "Descriptors are used unnormalised, as the paper appears to."
        ),
        f"Positives are pairs with overlap O >= {config['eval']['positive_overlap']:g}: the paper's text says "
        f"'less than 30 %', which contradicts its use of 30 % as the geometric-alignment threshold; read as a "
        f"slip.",
        "Calibration of the joint model on a held-out synthetic trajectory (config `roles.calibration`) "
        "unless a real calibration sequence is configured; the paper used ICL-NUIM living room 3.",
        "Evaluation on held-out synthetic rooms plus the real sample sequences configured "
        f"({', '.join(inp.import_keys) or 'none'}), not the paper's 20 ICL-NUIM / TUM / SUN3D sequences.",
        "MM-estimator: S-start from statsmodels' deterministic starting sets (Hubert et al. 2012) refined as "
        "robustbase refines its best candidates, instead of R's random subsampling; it reproduces R's lmrob "
        "on the stackloss data. Per-fit p-values come from statsmodels' sandwich covariance (not lmrob's "
        "avar1); significance is judged by the bootstrap percentile interval.",
        "The paper does not say which estimator gave its R^2 of O ~ D and O ~ I; both are reported.",
        "Place-recognition additions, not in the paper: a revisit protocol beside the paper's all pairs, the "
        "baselines Time, Depth-untrained, HHA-thumbnail and ORB-BoW, moving-block bootstrap intervals over "
        "frames with the thresholds fixed, paired differences, AP, F1 at the calibration threshold and Recall@N.",
    ]
    if config["overlap"]["method"] == "fast":
        acc = read_csv(inp.overlap_accuracy)
        if acc is not None and len(acc):
            a = acc.iloc[0]
            out.append(
                f"Overlap by the fast sparse-voxel approximation: measured in this run on {int(a['frames'])} frames "
                f"({int(a['pairs'])} pairs) of {a['sequence']}, mean |dO| {a['mean_abs_diff']:.4f} (max "
                f"{a['max_abs_diff']:.3f}) against the exact KD-tree count, label agreement "
                f"{100 * a['agree_at_0.3']:.1f} % at O >= 0.3 and {100 * a['agree_at_0.75']:.1f} % at O > 0.75 "
                "(overlap/accuracy.csv); `overlap.method: exact` gives the exact count."
            )
        else:
            out.append("Overlap by the fast sparse-voxel approximation (its error was not measured in this run).")
    out.append(depth_noise_departure(config))
    pn = config["posenet"]
    ae = config["render"]["lighting_dim"]["auto_exposure"]
    out.append(
        "PoseNet (Li et al.): a synthetic living room rendered with lights on (training) and at night (test) instead "
        "of the authors' Vicon arena, the night camera "
        + (
            f"with auto-exposure (to mean {ae['target']:g}, exposure up to {ae['max_exposure']:g}x, gain up to "
            f"{ae['max_gain']:g}x: brighter and noisier, assumptions in config/README.md)"
            if ae["enabled"]
            else "without auto-exposure (dark and noisy)"
        )
        + (
            ", depth with Kinect-like noise by day and night (posenet.noise)"
            if pn["noise"]
            else ", noise-free depth (posenet.noise off)"
        )
        + "; GoogLeNet at CPU size and "
        + (
            "initialised from the weights given"
            if pn["init_weights"]
            else "trained from scratch (no ImageNet/Places initialisation available)"
        )
        + "; see the PoseNet stage's metrics.json for its solver."
    )
    out.append(
        "PoseNet's quaternion loss is eq. 2's Euclidean term minimised over the target's two signs (q and -q are one "
        "rotation; equal to eq. 2 when the prediction is on the target's side), and its targets are not forced to "
        "qw >= 0, which put sign seams into the regression. Added, not in the paper: an extrapolation test set "
        f"(poses at least {pn['extrapolation_min_m']:g} m from every training pose), the nearest-neighbour and "
        "mean-pose baselines, and block-bootstrap intervals with paired per-frame differences."
    )
    return out


def joint_intensity_departure(config: dict) -> str:
    """Which intensity the joint model's I term reads (joint.intensity), and whether its counts compare with the
    paper's 12 of 20 (a pretrained PlacesNet there)."""
    if config["joint"]["intensity"] == "intensity_imagenet":
        return (
            " The joint model's I term is Intensity-ImageNet (joint.intensity: intensity_imagenet): "
            "EfficientNet-Lite0 with ImageNet weights, a pretrained net that never saw the rooms, in PlacesNet's "
            "role [25] (the paper also compared an ImageNet CaffeNet); the joint-vs-intensity counts answer the "
            "paper's question, with another pretrained net."
        )
    return " The joint model's I term is the Intensity method (joint.intensity: intensity)" + (
        ", as in the paper."
        if config["intensity"]["weights"]
        else ", a net trained on the same synthetic rooms as the depth net, so the joint-vs-intensity counts "
        "do not answer the paper's question (joint.intensity: intensity_imagenet with descriptors.imagenet "
        "does)."
    )


def depth_noise_departure(config: dict) -> str:
    """Which synthetic renders went through the Kinect-like depth model, and why (the paper's were noise-free)."""
    if config["render"]["noise"]["enabled"]:
        return (
            "Every place-recognition render has Kinect-like depth noise (render.noise.enabled); the paper's was "
            "noise-free."
        )
    train, ev = config["siamese"]["train_noise"], config["eval"]["depth_noise"]
    if not train and not ev:
        return "Place-recognition depth is noise-free, as the paper's (siamese.train_noise and eval.depth_noise false)."
    which = " and ".join(
        w for w, on in (("Siamese training/validation", train), ("synthetic calibration/evaluation", ev)) if on
    )
    return (
        f"The {which} renders have Kinect-like depth noise (Nguyen et al. 2012: axial, lateral, disparity "
        "quantisation, holes), chosen a priori because every target sensor is noisy; the paper trained on "
        "noise-free depth. The overlap ground truth always comes from the clean depth."
    )


def declared_departures(meta_files: Sequence[str]) -> list[str]:
    """Departures the descriptor stage records in its meta.yaml files (`departures:`), once each.

    The L2 normalisation is left out: `departures` states it from the same config key.
    """
    from ..descriptors import L2_DEPARTURE

    out: list[str] = []
    for p in meta_files:
        for d in read_yaml(p).get("departures", []) or []:
            if d == L2_DEPARTURE:
                continue
            item = f"Descriptors (as the stage records it): {d.rstrip('.')}."
            if item not in out:
                out.append(item)
    return out


def section_departures(doc: Doc, items: list[str]) -> None:
    doc.h(2, "7. Departures from the papers")
    doc.add(*[f"- {x}" for x in items])
