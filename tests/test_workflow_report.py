"""The joint, evaluate and report stages in the shared smoke run: every table and figure exists, has the expected
content, and report.md references it; `snakemake --report` builds the HTML report."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT, snakemake

from synthloc import config as slconfig
from synthloc.plan import Plan

# as the workflow sees it: the default config with the smoke overlay
SMOKE = slconfig.load(ROOT / "config" / "config.yaml", overlays=(ROOT / "config" / "smoke.yaml",))
PLAN = Plan(SMOKE, ROOT)
PNG = b"\x89PNG\r\n\x1a\n"


def expected_files() -> list[str]:
    """Tables and figures the report draws on (relative to results/) for the smoke config."""
    files = [
        "joint/coefficients.csv",
        "joint/model_comparison.csv",
        "joint/models.json",
        "eval/fscores.csv",
        "eval/pr_curves.png",
        "eval/fig2.png",
        "shards/summary.csv",
        "shards/overlap_hist.png",
        "manifest.tsv",
    ]
    files += [f"overlap/{k.id}/overlap.png" for k in PLAN.eval_sequences()]
    nets = ["depth"] + ([] if SMOKE["intensity"]["weights"] else ["rgb"])
    files += [f"models/siamese/{n}/{f}" for n in nets for f in ("train_log.csv", "loss.png")]
    files += [f"datasets/{d}/{n}/import.yaml" for d, n in PLAN.datasets]
    if PLAN.posenet_enabled():
        files += [f"posenet/{PLAN.posenet_scene}/{f}" for f in ("table2.csv", "cdf.png", "fig5.png")]
    return files


@pytest.mark.workflow
def test_every_table_and_figure_exists(smoke_results):
    for f in expected_files():
        p = smoke_results / f
        assert p.is_file() and p.stat().st_size > 0, f
        if f.endswith(".png"):
            assert p.read_bytes()[:8] == PNG, f


@pytest.mark.workflow
def test_report_references_them_and_links_resolve(smoke_results):
    text = (smoke_results / "report.md").read_text()
    links = re.findall(r"\]\(([^)]+)\)", text) + re.findall(r'src="([^"]+)"', text)
    for f in expected_files():
        assert f in links, f"report.md does not reference {f}"
    for link in links:
        assert not Path(link).is_absolute(), link
        assert (smoke_results / link).exists(), link
    for heading in (
        "Data sets and roles",
        "Siamese training",
        "Joint depth-intensity model",
        "Place recognition",
        "PoseNet",
        "This run against the papers",
        "Departures from the papers",
        "Provenance",
    ):
        assert heading in text
    assert re.search(r"config digest: `[0-9a-f]{16}`", text)
    manifest = (smoke_results / "manifest.tsv").read_text()
    assert "report.md" in manifest and "eval/fscores.csv" in manifest


@pytest.mark.workflow
def test_joint_and_evaluation_contents(smoke_results):
    comp = pd.read_csv(smoke_results / "joint/model_comparison.csv")
    assert set(comp["model"]) >= {"D", "I", "D + I", "D + I + D:I", "I + D:I"}
    assert set(comp["estimator"]) == {"OLS", "MM"}
    assert (comp["n_fits"] + comp["n_failed"] == SMOKE["joint"]["n_bootstrap"]).all()
    models = json.loads((smoke_results / "joint/models.json").read_text())
    assert set(models["models"]) == set(SMOKE["joint"]["eval_models"])
    assert models["mm"]["efficiency"] == 0.95 and models["mm"]["breakdown_point"] == 0.5
    fs = pd.read_csv(smoke_results / "eval/fscores.csv")
    assert set(fs["key"]) == {k.id for k in PLAN.eval_sequences()}
    methods = {"Depth", "Depth-untrained", "HHA-thumbnail", "Thumbnail", "Intensity", "ORB-BoW", "Time"}
    methods |= {"Intensity-ImageNet"}  # smoke.yaml turns descriptors.imagenet on
    methods |= {f"Joint-{e} ({m})" for m in SMOKE["joint"]["eval_models"] for e in ("OLS", "MM")}
    assert set(fs["method"]) == methods and set(fs["protocol"]) == {"revisit", "all_pairs"}
    assert fs["positive_rate"].between(0, 1).all()
    gap = json.loads((smoke_results / "eval/revisit_gap.json").read_text())
    assert gap["gap_s"] > 0 and {r["sequence"] for r in gap["sequences"]} == {k.id for k in PLAN.gap_sequences()}
    assert not {r["sequence"] for r in gap["sequences"]} & {k.id for k in PLAN.sequences("evaluation")}
    rv = fs[fs["protocol"] == "revisit"].groupby("key")["n_pairs"].first()
    for key, n_pairs in rv.items():  # exactly the pairs more than the gap apart, by the frames' own timestamps
        t = pd.read_csv(smoke_results / "descriptors" / key / "frames.csv")["timestamp"].to_numpy()
        i, j = np.triu_indices(len(t), k=1)
        assert n_pairs == int((np.abs(t[j] - t[i]) > gap["gap_s"] + 1e-3).sum()), key
    assert (rv < fs[fs["protocol"] == "all_pairs"].groupby("key")["n_pairs"].first()).any()
    diffs = pd.read_csv(smoke_results / "eval/differences.csv")
    assert {"Depth - Time", "Depth - Depth-untrained", "Intensity-ImageNet - Intensity"} <= set(diffs["comparison"])
    # smoke.yaml's joint.intensity intensity_imagenet: the joint models' I term is Intensity-ImageNet, and the
    # paper's claim (joint, and depth, minus it) is computed on every evaluated sequence, with intervals
    assert models["intensity"] == {"file": "intensity_imagenet.npy", "method": "Intensity-ImageNet"}
    claim = {f"Joint-{e} ({m}) - Intensity-ImageNet" for m in SMOKE["joint"]["eval_models"] for e in ("OLS", "MM")}
    claim |= {"Depth - Intensity-ImageNet"}
    got = diffs[diffs["claim"]]
    assert set(got["comparison"]) == claim and set(got["key"]) == set(fs["key"])
    assert not [c for c in diffs["comparison"] if c.startswith("Joint-") and c.endswith(" - Intensity")]
    labels = fs[fs["method"].str.startswith("Joint-")]["label"]
    assert labels.str.endswith(", I = Intensity-ImageNet").all()


CATEGORIES = ("Scenes", "Render", "Overlap", "Siamese", "Descriptors", "Joint", "Place recognition", "PoseNet", "Scan")


def report_results(html: str) -> tuple[dict, dict]:
    """The categories ({category: {subcategory: [paths]}}) and results ({path: record}) of a Snakemake 9 HTML
    report, from the JSON its page script is built from."""
    cats = re.search(r"var categories = (\{.*?\});\n", html, re.S)
    results = re.search(r"var results = (\{.*?\});\n", html, re.S)
    assert cats and results, "no categories/results JSON in the report (Snakemake's report format changed?)"
    return json.loads(cats.group(1)), json.loads(results.group(1))


def test_report_results_reads_a_planted_page():
    page = 'var results = {"a.png": {"caption": "<p>x</p>"}};\nvar categories = {"Scenes": {"s": ["a.png"]}};\n'
    assert report_results(page) == ({"Scenes": {"s": ["a.png"]}}, {"a.png": {"caption": "<p>x</p>"}})


@pytest.mark.workflow
def test_snakemake_html_report(smoke_run, tmp_path):
    out = tmp_path / "report.html"
    p = snakemake(smoke_run, "all", "--cores", "1", "--report", str(out))
    html = out.read_text(errors="replace")
    assert out.stat().st_size > 10_000 and "fig2.png" in html and "fscores.csv" in html
    assert "Undefined substitution" not in p.stderr and "ERROR/" not in p.stderr  # captions are valid rst
    cats, results = report_results(html)
    for c in CATEGORIES:
        items = [f for files in cats.get(c, {}).values() for f in files]
        assert items, f"report category {c!r} is missing or empty (categories: {sorted(cats)})"
        for f in items:
            assert len(re.sub(r"<[^>]+>", "", results[f]["caption"]).split()) >= 15, f"{f}: no caption"
    # captions show the run's config values (Jinja): the Siamese curve names the smoke config's iterations
    siamese = [results[f]["caption"] for files in cats["Siamese"].values() for f in files if f.endswith("loss.png")]
    assert siamese and all(re.search(r"\b40\s+iterations\s+of 32 pairs", re.sub(r"<[^>]+>", "", c)) for c in siamese)
    # every figure and table report.md links is in the HTML report
    text = (smoke_run / "results" / "report.md").read_text()
    links = set(re.findall(r"\]\(([^)]+)\)", text) + re.findall(r'src="([^"]+)"', text))
    in_report = {str(Path(f).relative_to("results")) for f in results}
    assert links and links <= in_report, sorted(links - in_report)
    for png in ("render/{}/{}/on_preview.png", "datasets/{}/{}_preview.png", "descriptors/{}/{}/distances.png"):
        assert any(re.fullmatch(png.format("[^/]+", "[^/]+").replace(".", r"\."), f) for f in in_report), png
