# report stage: results/report.md (read instead of the logs) and the manifest of every artefact. It depends on
# every other stage's targets, so `snakemake all` ends with it. `snakemake --report` builds the HTML report from
# the figures and tables marked with report() and the captions in workflow/report/.


report: "../report/workflow.rst"


REPORT_NETS = PLAN.siamese_nets()
REPORT_OVERLAP = PLAN.overlap_sequences()
REPORT_REAL = [f"{d}/{n}" for d, n in PLAN.datasets]
# the PoseNet rooms' folders (none when PoseNet is disabled)
REPORT_POSENET = [posenet_file("", room).rstrip("/") for room in PLAN.posenet_rooms(R)]

REPORT_INPUTS = {
    "overlap_npy": [overlap_file(k=k) for k in REPORT_OVERLAP],
    "overlap_png": [overlap_file("overlap.png", k) for k in REPORT_OVERLAP],
    "train_logs": [siamese_file("train_log.csv", n) for n in REPORT_NETS],
    "loss_pngs": [siamese_file("loss.png", n) for n in REPORT_NETS],
    "siamese_timings": [siamese_file("timing.json", n) for n in REPORT_NETS],
    "siamese_validation": [siamese_file("validation.csv", n) for n in REPORT_NETS],
    "imports": [dataset_dir(k) for k in REPORT_REAL],  # directory outputs of import_dataset
    "meta": [descriptor_file(DESCRIPTOR_META, k) for k in PLAN.descriptor_sequences()],
    "per_sequence": [per_sequence_file(k) for k in PLAN.joint_per_sequence()],
    "posenet_tables": [f"{r}/table2.csv" for r in REPORT_POSENET],
    "posenet_cdfs": [f"{r}/cdf.png" for r in REPORT_POSENET],
    "posenet_fig5s": [f"{r}/fig5.png" for r in REPORT_POSENET],
    "posenet_timings": [f"{r}/timing.csv" for r in REPORT_POSENET],
    "scan_runs": [scan_file("reloc", s) for s in PLAN.scans()],
    "scan_tops": [scan_file("top.png", s) for s in PLAN.scans()],
    "scan_cdfs": [scan_file("cdf.png", s) for s in PLAN.scans()],
    # every other stage's final files (read when the DAG is built, after every rule file is included): the report
    # is the last job of `all`
    "everything": targets_except("report"),
}
if PLAN.accuracy_sequence():
    REPORT_INPUTS["overlap_accuracy"] = overlap_accuracy_file()
if PLAN.siamese_enabled():
    REPORT_INPUTS.update(shards_summary=shard_file("summary.csv"), overlap_hist=shard_file("overlap_hist.png"))
if PLAN.descriptor_sequences():
    REPORT_INPUTS.update(
        fscores=eval_file("fscores.csv"),
        fig2=eval_file("fig2.png"),
        pr_png=eval_file("pr_curves.png"),
        differences=eval_file("differences.csv"),
        eval_summary=eval_file("summary.csv"),
        revisit_gap=revisit_gap_file(),
        fig2_all=eval_file("fig2_all_pairs.png"),
        gap_png=eval_file("gap_curve.png"),
    )
if PLAN.joint_enabled():
    REPORT_INPUTS.update(
        coefficients=joint_file("coefficients.csv"),
        comparison=joint_file("model_comparison.csv"),
        models=joint_models_file(),
    )


rule write_report:
    input:
        **REPORT_INPUTS,
    output:
        report=report(
            report_file("report.md"), caption="../report/report.rst", category="Report", subcategory="this run"
        ),
        manifest=report(
            report_file("manifest.tsv"), caption="../report/manifest.rst", category="Report", subcategory="this run"
        ),
    log:
        log_of("write_report", "all"),
    benchmark:
        bench_of("write_report", "all")
    conda:
        "../../envs/stats.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    params:
        overlap_keys=[k.id for k in REPORT_OVERLAP],
        overlap_roles=[PLAN.role_label(k) for k in REPORT_OVERLAP],
        nets=REPORT_NETS,
        import_keys=REPORT_REAL,
        other_roles=PLAN.other_roles(),
        posenet_rooms=[Path(r).name for r in REPORT_POSENET],
        scans=PLAN.scans(),
        config=config,
        digest=slconfig.digest(config),
        root=rule_path(workflow.basedir),
        bench_dir="benchmarks",
        code=code("report", "manifest", "descriptors", "scan.tune"),
    script:
        "../scripts/write_report.py"


TARGETS["report"] = [report_file("report.md"), report_file("manifest.tsv")]


rule report:
    input:
        stage_targets("report"),
