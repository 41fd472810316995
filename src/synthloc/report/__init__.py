"""The run's report: `results/report.md`, read instead of the logs, and the artefact manifest.

It gathers what the stages wrote (data set sizes and roles, overlap histograms, training curves, the joint
model's R^2 and coefficients, the F-scores with their floors and intervals, PoseNet's Table II when PoseNet ran),
sets this run's numbers beside the papers', says which findings it reproduces, lists every departure from the
papers, and ends with provenance (git commit, config digest, package versions, seeds, device, wall time per
stage from `benchmarks/`). Figures and links are relative, so the report reads in place (and on GitHub).
Optional inputs (PoseNet, real data sets, the joint model) may be absent: their sections say so.

This package module is the entry point (`write_report`, called by workflow/scripts/write_report.py, and `build`,
which assembles the Markdown); the report's parts live in submodules, none of which imports this one:
`common` (inputs, the Markdown document, tables), `sections` (sections 1-5, what the stages measured),
`papers` (sections 6-7, this run against the papers and the departures) and `provenance` (section 8).
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

from ..utils import atomic_write
from .common import Doc, Inputs
from .papers import declared_departures, departures, findings, section_departures, section_findings
from .posenet import section_posenet
from .provenance import precision_used, section_provenance, seeds_used
from .recognition import section_eval
from .scan import section_scans
from .sections import section_data, section_joint, section_training

log = logging.getLogger("synthloc.report")


def build(
    inp: Inputs,
    config: dict,
    out_md: str,
    *,
    digest: str,
    root: str,
    bench_dir: str,
    manifest_name: str = "manifest.tsv",
) -> str:
    """The report's Markdown text."""
    doc = Doc(out_md)
    doc.add(
        "# synthloc report",
        "",
        "Place recognition with a Siamese depth network trained on synthetic rooms, joined with intensity "
        "by a robust model of overlap (Sizikova et al. 2016), and PoseNet relocalisation from depth "
        "(Li et al. 2016). Every number below was computed by this run; the papers' values stand beside "
        f"them. All artefacts, with sizes and SHA-256: [{manifest_name}]({manifest_name}).",
    )
    section_data(doc, inp, config)
    section_training(doc, inp, config)
    jr = section_joint(doc, inp, config)
    er = section_eval(doc, inp, config)
    pr = section_posenet(doc, inp, config)
    section_scans(doc, inp, config)
    section_findings(doc, findings(jr, er, pr))
    section_departures(doc, departures(config, inp, inp.nets) + declared_departures(inp.meta))
    section_provenance(doc, config, digest, root, bench_dir, seeds_used(config), precision_used(inp, config))
    return doc.text()


def write_manifest(results_dir: str | Path, out_path: str | Path) -> None:
    """Every artefact under results/ with size and SHA-256 (synthloc.manifest, imported when needed)."""
    from .. import manifest

    manifest.write_manifest(results_dir, out_path)


def write_report(
    inp: Inputs,
    config: dict,
    out_md: str,
    out_manifest: str,
    *,
    results_dir: str,
    digest: str,
    root: str,
    bench_dir: str = "benchmarks",
) -> None:
    """Rule write_report: report.md, then the manifest of every artefact (the report included)."""
    text = build(
        inp,
        config,
        out_md,
        digest=digest,
        root=root,
        bench_dir=bench_dir,
        manifest_name=os.path.relpath(Path(out_manifest).resolve(), Path(out_md).resolve().parent),
    )
    with atomic_write(out_md, "w") as fh:
        fh.write(text)
    log.info("report: %s (%d lines)", out_md, text.count("\n"))
    write_manifest(results_dir, out_manifest)


def main(conf, inputs, outputs, threads: int = 1) -> str:
    """Rule write_report: report.md and manifest.tsv from every stage's outputs (each an input of the rule, named
    as `Inputs` names it) and the run's validated `config`."""
    from dataclasses import fields

    given = {f.name: inputs.get(f.name) for f in fields(Inputs) if f.name in inputs.keys() and f.name != "imports"}
    lists = {k: list(v) for k, v in given.items() if not isinstance(v, str)}
    inp = Inputs(
        **{**given, **lists},
        imports=[f"{d}/import.yaml" for d in inputs.imports],
        overlap_keys=list(conf["overlap_keys"]),
        overlap_roles=list(conf["overlap_roles"]),
        nets=list(conf["nets"]),
        import_keys=list(conf["import_keys"]),
        posenet_rooms=list(conf["posenet_rooms"]),
        other_roles=dict(conf["other_roles"]),
        scans=list(conf["scans"]),
    )
    return write_report(
        inp,
        dict(conf["config"]),
        outputs.report,
        outputs.manifest,
        results_dir=str(Path(outputs.report).parent),
        digest=conf["digest"],
        root=conf["root"],
        bench_dir=conf["bench_dir"],
    )
