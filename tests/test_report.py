"""The report: built from a synthetic results tree (every stage's files faked in the documented formats)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import loop_sequence

from synthloc import config as slconfig
from synthloc import evaluate as ev
from synthloc import joint, report
from synthloc.joint import per_sequence
from synthloc.joint import summary as joint_summary
from synthloc.report import common, papers, provenance, recognition

ROOT = Path(__file__).resolve().parents[1]


def png(path: Path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig = plt.figure(figsize=(1, 1))
    fig.savefig(path, format="png")
    plt.close(fig)
    return str(path)


def fake_results(tmp_path: Path, posenet=True, real=True, joint_on=True) -> tuple[report.Inputs, Path]:
    """A results tree as the stages write it, with small synthetic contents."""
    R = tmp_path / "results"
    seqs = {"room/t00": "siamese_train", "room/t02": "calibration", "room/t03": "evaluation"}
    if real:
        seqs["tum/cabinet"] = "evaluation"
    ov_npy, ov_png = [], []
    for k, (key, role) in enumerate(seqs.items()):
        s = loop_sequence(30, k, noise=(0.4, 0.25, 0.6))
        d = R / "overlap" / key
        d.mkdir(parents=True)
        np.save(d / "overlap.npy", s["overlap"])
        ov_npy.append(str(d / "overlap.npy"))
        ov_png.append(png(d / "overlap.png"))
        if role in ("calibration", "evaluation"):
            dd = R / "descriptors" / key
            dd.mkdir(parents=True)
            for m in ("depth", "intensity", "thumbnail"):
                np.save(dd / f"{m}.npy", s[m])
            for m, src in (
                ("depth_untrained", "thumbnail"),
                ("hha_thumbnail", "depth"),
                ("orb_bow", "intensity"),
                ("intensity_imagenet", "intensity"),
            ):
                np.save(dd / f"{m}.npy", s[src])
            pd.DataFrame({"index": range(30), "timestamp": np.arange(30) / 3.0}).to_csv(dd / "frames.csv", index=False)
            (dd / "meta.yaml").write_text(
                "intensity_network: Siamese RGB (synthetic)\ndepartures: ['raw fc6 replaced by pool5 (a test)']\n"
            )
    ev_keys = [k for k, r in seqs.items() if r in ("calibration", "evaluation")]
    models_json = None
    inp = report.Inputs()
    if joint_on:
        fits = []
        for text in ("D", "I", "I + D:I", "D + I + D:I"):
            out = R / "joint" / "fits" / f"{joint.parse_formula(text).slug}.csv"
            joint.fit_model_job(
                text,
                [str(R / "descriptors/room/t02/depth.npy")],
                [str(R / "descriptors/room/t02/intensity.npy")],
                [str(R / "overlap/room/t02/overlap.npy")],
                ["room/t02"],
                str(out),
                n_bootstrap=3,
                bootstrap_pairs=100,
                positive_overlap=0.3,
                seed=1,
                efficiency=0.95,
                breakdown_point=0.5,
            )
            fits.append(str(out))
        jd = R / "joint"
        joint_summary.summarise_job(
            fits,
            str(jd / "coefficients.csv"),
            str(jd / "model_comparison.csv"),
            str(jd / "models.json"),
            eval_models=["D + I + D:I", "I + D:I"],
            intensity="intensity",
            alpha=0.05,
            ci=0.95,
            efficiency=0.95,
            breakdown_point=0.5,
            n_bootstrap=3,
            bootstrap_pairs=100,
            positive_overlap=0.3,
            seed=1,
            calibration=["room/t02"],
        )
        models_json = str(jd / "models.json")
        inp.coefficients, inp.comparison, inp.models = (
            str(jd / "coefficients.csv"),
            str(jd / "model_comparison.csv"),
            models_json,
        )
    inp.per_sequence = []
    for key in ev_keys:
        out = R / "joint" / "per_sequence" / f"{key}.csv"
        per_sequence.per_sequence_job(
            key,
            seqs[key],
            str(R / "descriptors" / key / "depth.npy"),
            str(R / "descriptors" / key / "intensity.npy"),
            str(R / "overlap" / key / "overlap.npy"),
            str(out),
            models=["D", "I"],
            n_bootstrap=2,
            bootstrap_pairs=80,
            efficiency=0.95,
            breakdown_point=0.5,
            positive_overlap=0.3,
            seed=1,
        )
        inp.per_sequence.append(str(out))
    e = R / "eval"
    e.mkdir(parents=True)
    (e / "revisit_gap.json").write_text(
        json.dumps({"gap_s": 1.0, "source": "a test", "sequences": [{"sequence": "room/t02", "gap_s": 1.0}]})
    )
    out = {
        "fscores": "fscores.csv",
        "differences": "differences.csv",
        "summary": "summary.csv",
        "gap_curve": "gap_curve.csv",
        "pr": "pr_curves.csv",
        "pr_png": "pr_curves.png",
        "fig2": "fig2.png",
        "fig2_all": "fig2_all_pairs.png",
        "gap_png": "gap_curve.png",
    }
    out = {k: str(e / f) for k, f in out.items()}
    kinds = ["real sensor" if k.startswith("tum") else "procedural synthetic" for k in ev_keys]
    ev.run_job(
        ev_keys,
        [seqs[k] for k in ev_keys],
        kinds,
        {m: [str(R / "descriptors" / k / f"{stem}.npy") for k in ev_keys] for m, stem in ev.DESCRIPTORS.items()},
        [str(R / "overlap" / k / "overlap.npy") for k in ev_keys],
        [str(R / "descriptors" / k / "frames.csv") for k in ev_keys],
        [str(R / "descriptors" / k / "meta.yaml") for k in ev_keys],
        [None] * len(ev_keys),
        models_json,
        str(e / "revisit_gap.json"),
        {"thresholds": 20, "n_bootstrap": 20, "block_s": 1.0},
        3,
        out,
    )
    inp.fscores, inp.fig2, inp.pr_png = out["fscores"], out["fig2"], out["pr_png"]
    inp.differences, inp.eval_summary, inp.revisit_gap = out["differences"], out["summary"], str(e / "revisit_gap.json")
    inp.fig2_all, inp.gap_png = out["fig2_all"], out["gap_png"]
    (R / "shards").mkdir()
    pd.DataFrame(
        {
            "trajectory": ["room/t00", "all", "room/t01", "all"],
            "split": ["train", "train", "val", "val"],
            "pairs": [400, 400, 100, 100],
            "positives": [200, 200, 50, 50],
            "hard_share": [0.5, 0.5, 0.48, 0.48],
        }
    ).to_csv(R / "shards/summary.csv", index=False)
    inp.shards_summary, inp.overlap_hist = str(R / "shards/summary.csv"), png(R / "shards/overlap_hist.png")
    inp.overlap_keys, inp.overlap_roles = list(seqs), list(seqs.values())
    inp.overlap_npy, inp.overlap_png = ov_npy, ov_png
    inp.nets = ["depth", "rgb"]
    for net in inp.nets:
        d = R / "models/siamese" / net
        d.mkdir(parents=True)
        pd.DataFrame(
            {
                "iteration": [0, 10, 20],
                "train_loss": [np.nan, 0.5, 0.3],
                "val_loss": [0.7, 0.6, 0.4],
                "val_acc": [0.55, 0.6, 0.7],
                "val_auc": [0.625, 0.65, 0.8],
            }
        ).to_csv(d / "train_log.csv", index=False)
        png(d / "loss.png")
        timing = {"net": net, "train_seconds": 123.4, "images_per_s": 56.7, "log": []}
        (d / "timing.json").write_text(json.dumps(timing))
    inp.train_logs = [str(R / f"models/siamese/{n}/train_log.csv") for n in inp.nets]
    inp.siamese_timings = [str(R / f"models/siamese/{n}/timing.json") for n in inp.nets]
    inp.loss_pngs = [str(R / f"models/siamese/{n}/loss.png") for n in inp.nets]
    inp.meta = [str(R / "descriptors" / k / "meta.yaml") for k in ev_keys]
    if real:
        (R / "datasets/tum/cabinet").mkdir(parents=True)
        (R / "datasets/tum/cabinet/import.yaml").write_text(
            "source: ../shared/data/tum/fr3\nformat: tum\nframes: 30\ngravity: from poses\n"
        )
        inp.import_keys, inp.imports = ["tum/cabinet"], [str(R / "datasets/tum/cabinet/import.yaml")]
    if posenet:
        p = R / "posenet/room"
        p.mkdir(parents=True)
        rows = []
        for s, scale, dist in (("interpolation", 1.0, 0.2), ("extrapolation", 2.0, 0.9)):
            for i, t, r in (
                ("single", 0.6, 11),
                ("triple", 0.5, 9),
                ("normals", 0.4, 7),
                ("jet", 0.42, 7.5),
                ("rgb", 1.3, 30),
            ):
                rows.append((s, "PoseNet", i, 50, dist, scale * t, scale * r, scale * t - 0.7, -0.2, -0.05))
            rows.append((s, "nearest_neighbour", "depth", 50, dist, 0.7, 12, np.nan, np.nan, np.nan))
            rows.append((s, "mean_pose", "none", 50, dist, 1.0, 90, 0.3, 0.1, 0.5))
        t = pd.DataFrame(
            rows,
            columns=["test_set", "method", "input", "n_test", "median_train_dist_m", "median_t_m", "median_r_deg"]
            + ["dt_vs_nn_m", "dt_vs_nn_m_ci_low", "dt_vs_nn_m_ci_high"],
        )
        t["median_t_m_ci_low"], t["median_t_m_ci_high"] = t["median_t_m"] - 0.1, t["median_t_m"] + 0.1
        t["median_r_deg_ci_low"], t["median_r_deg_ci_high"] = t["median_r_deg"] - 1, t["median_r_deg"] + 1
        t["dr_vs_nn_deg"], t["dr_vs_nn_deg_ci_low"], t["dr_vs_nn_deg_ci_high"] = -1.0, -2.0, 0.5
        t.loc[t["method"] == "nearest_neighbour", ["dr_vs_nn_deg", "dr_vs_nn_deg_ci_low", "dr_vs_nn_deg_ci_high"]] = (
            np.nan
        )
        for c in ("mean_t_m", "mean_r_deg", "p75_t_m", "p75_r_deg", "p95_t_m", "p95_r_deg"):
            t[c] = 1.0
        t["within_025m_5deg"], t["block_frames"], t["ci_note"] = 0.2, 9, ""
        t.to_csv(p / "table2.csv", index=False)
        times = t[["test_set", "method", "input"]].assign(train_s=[100.0 + k % 7 for k in range(len(t))], infer_ms=5.25)
        times.to_csv(p / "timing.csv", index=False)
        inp.posenet_rooms, inp.posenet_tables = ["room"], [str(p / "table2.csv")]
        inp.posenet_timings = [str(p / "timing.csv")]
        inp.posenet_cdfs, inp.posenet_fig5s = [png(p / "cdf.png")], [png(p / "fig5.png")]
        inp.other_roles = {"room/t04": "posenet_train", "room/t05": "posenet_test"}
    b = tmp_path / "benchmarks"
    for rule, wc, s in (
        ("compute_overlap", "room/t00", 3.0),
        ("compute_overlap", "room/t02", 5.0),
        ("fit_joint_model", "D", 40.0),
        ("evaluate_place_recognition", "all", 2.5),
    ):
        f = b / rule / f"{wc}.tsv"
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(f"s\th:m:s\tmax_rss\n{s}\t0:00:0{int(s) % 10}\t100.0\n")
    return inp, R


def links(text: str) -> list[str]:
    return re.findall(r"\]\(([^)]+)\)", text) + re.findall(r'src="([^"]+)"', text)


@pytest.fixture
def cfg():
    return slconfig.load(ROOT / "config" / "smoke.yaml")


def test_full_report(tmp_path, cfg):
    inp, R = fake_results(tmp_path)
    out = R / "report.md"
    report.write_report(
        inp,
        cfg,
        str(out),
        str(R / "manifest.tsv"),
        results_dir=str(R),
        digest=slconfig.digest(cfg),
        root=str(ROOT),
        bench_dir=str(tmp_path / "benchmarks"),
    )
    text = out.read_text()
    for h in (
        "1. Data sets and roles",
        "2. Siamese training",
        "3. Joint depth-intensity model",
        "4. Place recognition",
        "5. PoseNet",
        "6. This run against the papers",
        "7. Departures",
        "8. Provenance",
    ):
        assert h in text
    # every link and image is relative and resolves from the report's folder
    ls = links(text)
    assert ls and not any(Path(p).is_absolute() for p in ls)
    for p in ls:
        assert (out.parent / p).exists(), p
    for f in (
        "eval/fig2.png",
        "eval/pr_curves.png",
        "eval/fscores.csv",
        "joint/model_comparison.csv",
        "joint/coefficients.csv",
        "shards/overlap_hist.png",
        "models/siamese/depth/loss.png",
        "posenet/room/table2.csv",
        "posenet/room/cdf.png",
        "posenet/room/fig5.png",
        "manifest.tsv",
    ):
        assert f in ls, f
    # the Siamese pairs' split totals (a column per split) and the untrained validation AUC beside the trained one
    assert (
        "| pairs | 400 | 100 |" in text
        and re.search(r"\| pairs of the split \| train \| val \|", text)
        and re.search(r"\| hard_share \| 0\.5\d* \| 0\.48", text)
    )
    assert (
        "| room/t00 | train |" not in text and "drawn only from frames more than the evaluation's revisit gap" in text
    )
    assert re.search(r"\| untrained val_auc \|", text) and re.search(r"\| 0\.800 \| 0\.625 \|", text)
    # the paper's numbers beside ours
    assert "| I + D:I | MM |" in text and "0.700" in text  # paper column of the comparison table
    assert "12 of 20" in text
    assert "comparisons with Intensity are not the paper's" in text  # the intensity net is not PlacesNet
    assert "### 4.1 Revisit protocol" in text and text.index("4.1 Revisit") < text.index("4.2 All-pairs")
    assert "Depth - Time" in text and "Depth - Depth-untrained" in text and "false wins expected by chance" in text
    assert "eval/differences.csv" in ls and "eval/gap_curve.png" in ls
    assert text.count("1.24 m / 29.10 deg") == 1  # Li et al. Table II beside PoseNet rgb, on the interpolation set
    # the times from the side files: Table II's train_s / infer_ms per row, the Siamese seconds and images/s; the
    # medians with their intervals, the paired per-frame differences to nearest neighbour
    row = r"\| interpolation \| PoseNet \| triple \| 50 \| 0\.200 \| 0\.50 \[0\.40, 0\.60\] \| 9\.0 \[8\.0, 10\.0\] \| "
    assert re.search(
        row + r"-0\.20 \[-0\.20, -0\.05\] \| -1\.0 \[-2\.0, 0\.5\] \|.* 101\.000 \| 5\.250 \| 0\.51 m", text
    )
    assert re.search(
        r"\| interpolation \| nearest_neighbour \| depth \|.* \| - \| - \|.* 105\.000 \| 5\.250 \| - \|", text
    )
    assert re.search(
        r"\| extrapolation \| PoseNet \| triple \| 50 \| 0\.900 \| 1\.00 \[0\.90, 1\.10\] \|.* \| - \|", text
    )
    assert "| 123.400 | 56.700 |" in text and "timing not recorded" not in text
    assert "posenet/room/timing.csv" in ls
    assert re.search(r"Joint-MM \(I \+ D:I\) beats Intensity, the RGB Siamese net .* \| \d of \d \(losses", text)
    # findings with verdicts
    assert "intensity explains overlap better than depth" in text and "reproduced" in text
    # the per-sequence refits: one row per evaluated sequence, OLS / MM cells, and their finding
    assert "refitted on each evaluated sequence alone" in text
    assert re.search(r"\| room/t03 \| evaluation \| [0-9.]+ \| [0-9.]+ / [0-9.]+ \| [0-9.]+ / [0-9.]+ \|", text)
    assert re.search(r"I > D on \d of 3; median", text)
    assert "room (interpolation): every depth encoding beats dim colour" in text
    assert re.search(
        r"room \(extrapolation, median distance to training 0\.90 m\): PoseNet \(normals, .* \| supported", text
    )
    assert "dim colour at night is degraded but informative" in text
    # departures and provenance
    for s in ("SceneNet", "Gupta et al.", "L2-normalised", "less than 30 %", "Places205"):
        assert s in text, s
    assert text.count("raw fc6 replaced by pool5 (a test)") == 1  # declared by the stage, listed once
    assert slconfig.digest(cfg) in text and "git commit" in text and "statsmodels" in text
    assert "| joint | fit_joint_model | 1 | 40.0 | 40.0 |" in text
    assert "| overlap | compute_overlap | 2 | 8.0 | 5.0 |" in text
    assert "| all | (sum) | 4 | 50.5 | 40.0 |" in text
    # the manifest lists the report itself
    man = (R / "manifest.tsv").read_text()
    assert "report.md" in man and "eval/fscores.csv" in man


def test_report_without_posenet_real_data_or_joint(tmp_path, cfg):
    inp, R = fake_results(tmp_path, posenet=False, real=False, joint_on=False)
    out = R / "report.md"
    report.write_report(
        inp,
        cfg,
        str(out),
        str(R / "manifest.tsv"),
        results_dir=str(R),
        digest="x",
        root=str(tmp_path),
        bench_dir=str(tmp_path / "nobench"),
    )
    text = out.read_text()
    assert "PoseNet is disabled" in text
    assert "No real data sets" in text
    assert "Not fitted: the configuration has no calibration sequence" in text
    assert "refitted on each evaluated sequence alone" in text  # the diagnostic needs no calibration
    assert "not a git checkout" in text and "(no benchmark files found)" in text
    for p in links(text):
        assert (out.parent / p).exists(), p
    assert "Joint-MM" not in text


def test_report_without_timing_side_files_says_so(tmp_path, cfg):
    """Without timing.json / timing.csv the times are "not recorded", never guessed from other files."""
    inp, R = fake_results(tmp_path, real=False, joint_on=False)
    inp.siamese_timings, inp.posenet_timings = [inp.siamese_timings[0]], []
    Path(inp.siamese_timings[0]).unlink()  # depth: no timing.json; rgb: none given
    text = report.build(inp, cfg, str(R / "report.md"), digest="x", root=str(tmp_path), bench_dir="none")
    assert "Training time of the depth, rgb net: timing not recorded" in text
    assert "Training and inference times (train_s, infer_ms): timing not recorded" in text


def test_departures_follow_config(cfg):
    inp = report.Inputs()
    d = " ".join(papers.departures(cfg, inp, []))
    assert "no Places205 weights" in d and "trained from scratch" in d
    cfg2 = dict(
        cfg,
        intensity={"weights": "places/alexnet.pth"},
        posenet=dict(cfg["posenet"], init_weights="g.pt"),
        descriptors=dict(cfg["descriptors"], l2_normalise=False),
    )
    d2 = " ".join(papers.departures(cfg2, inp, []))
    assert "places/alexnet.pth" in d2 and "initialised from the weights given" in d2 and "unnormalised" in d2


def test_tables():
    lines = common.md_table(pd.DataFrame({"x": [1, 2], "y": [0.12345, np.nan], "z": ["a|b", True]}))
    assert lines[0] == "| x | y | z |" and lines[2] == "| 1 | 0.123 | a\\|b |" and lines[3] == "| 2 | - | yes |"


def test_wide_tables_bold_the_best_and_mark_wins():
    fs = pd.DataFrame(
        {
            "key": ["s"] * 3,
            "kind": ["real sensor"] * 3,
            "role": ["evaluation"] * 3,
            "method": ["Depth", "Intensity", "Time"],
            "best_f1": [0.929, 0.95, 0.93],
            "best_f1_low": [0.92, 0.94, np.nan],
            "best_f1_high": [0.94, 0.96, np.nan],
            "floor_f1": [0.929] * 3,
            "positive_rate": [0.868] * 3,
        }
    )
    row = recognition.wide(fs, "best_f1").iloc[0]
    assert row["Intensity"] == "**0.950 [0.94, 0.96]**" and row["Depth"] == "0.929 [0.92, 0.94]"
    assert row["Time"] == "0.930" and row["kind"] == "real sensor"
    d = pd.DataFrame(
        {
            "key": ["s", "s"],
            "comparison": ["Depth - Time", "Intensity - Time"],
            "metric": ["best_f1"] * 2,
            "diff": [0.05, -0.02],
            "low": [0.01, -0.05],
            "high": [0.09, 0.01],
            "win": [True, False],
            "loss": [False, False],
            "counted": [True, True],
        }
    )
    row = recognition.diff_table(d, "best_f1").iloc[0]
    assert row["Depth - Time"] == "+0.050 [+0.01, +0.09] +" and row["Intensity - Time"] == "-0.020 [-0.05, +0.01]"


def test_departures_count_synthetic_trajectories_and_state_l2_once(cfg, tmp_path):
    inp = report.Inputs(
        overlap_keys=["a/t00", "a/t01", "tum/x"], import_keys=["tum/x"], other_roles={"b/t00": "posenet_train"}
    )
    d = papers.departures(cfg, inp, [])
    assert any(x.startswith("Trajectories: 3 in this run") for x in d)
    from synthloc.descriptors import L2_DEPARTURE

    meta = tmp_path / "meta.yaml"
    meta.write_text(f"departures: ['{L2_DEPARTURE}', 'pool5 instead of fc6']\n")
    declared = papers.declared_departures([str(meta), str(meta)])
    assert declared == ["Descriptors (as the stage records it): pool5 instead of fc6."]
    assert sum("L2-normalised" in x for x in d + declared) == 1


def test_every_benchmarked_rule_has_a_stage():
    """The wall-time table groups rules by stage: a rule with a benchmark must be named in STAGE_OF_RULE."""
    text = "\n".join(p.read_text() for p in sorted((ROOT / "workflow" / "rules").glob("*.smk")))
    blocks = re.split(r"^(?:local)?rule (\w+):", text, flags=re.M)
    benchmarked = {name for name, body in zip(blocks[1::2], blocks[2::2]) if "\n    benchmark:" in body}
    assert {"render_sequence", "fit_joint_per_sequence", "write_report"} <= benchmarked
    assert benchmarked <= set(provenance.STAGE_OF_RULE), benchmarked - set(provenance.STAGE_OF_RULE)


def test_the_papers_claim_verdict_counts_decided_wins_only():
    """The joint model against Intensity-ImageNet is judged in both protocols from the claim rows: a win needs the
    decided flag (an interval clear of 0 by less than two Monte Carlo errors is too close to call, not a win);
    reproduced only with wins on more than half the counted sequences; none without claim rows."""
    from synthloc.report.recognition import claim_verdicts

    def rows(wins, close, protocol):
        out = []
        for k, (w, c) in enumerate(zip(wins, close)):
            for comp, method in (
                ("Joint-MM (D + I + D:I) - Intensity-ImageNet", "Joint-MM (D + I + D:I)"),
                ("Joint-OLS (D + I + D:I) - Intensity-ImageNet", "Joint-OLS (D + I + D:I)"),
            ):
                out.append(
                    {
                        "key": f"r/s{k}",
                        "kind": "procedural synthetic" if k < 2 else "real",
                        "protocol": protocol,
                        "metric": "average_precision",
                        "comparison": comp,
                        "method": method,
                        "claim": True,
                        "win": w,
                        "loss": False,
                        "too_close": c,
                        "counted": True,
                    }
                )
        return out

    d = pd.DataFrame(
        rows([True, True, True, False], [False] * 4, "revisit")
        + rows([True, False, False, False], [False, True, True, False], "all_pairs")
    )
    v = claim_verdicts(d)
    assert len(v) == 2 and all(r["claim"].startswith("Joint-MM") for r in v)  # MM only: OLS stays in the tables
    rev, allp = (next(r for r in v if f"{p}, AP)" in r["claim"]) for p in ("revisit", "the paper's protocol"))
    assert rev["verdict"] == "reproduced" and "wins 3 of 4 (synthetic 2 of 2, benchmark/real 1 of 2)" in rev["this run"]
    assert allp["verdict"] == "not reproduced" and "too close to call 2" in allp["this run"]
    assert claim_verdicts(d.assign(claim=False)) == []
