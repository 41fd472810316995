# report stage: results/report.md (read instead of the logs) and the manifest of every artefact. It depends on
# every other stage's targets, so `snakemake all` ends with it. `snakemake --report` builds the HTML report from
# the figures and tables marked with report() and the captions in workflow/report/.


report: "../report/workflow.rst"


REPORT_NETS = ["depth"] + ([] if config["intensity"]["weights"] else ["rgb"])
REPORT_OVERLAP = PLAN.overlap_sequences()
REPORT_ROLES = [PLAN.role_of[(k.dataset, k.sequence)] if k.synthetic else
                ",".join(PLAN.dataset(k.dataset, k.sequence).get("roles", [])) for k in REPORT_OVERLAP]
REPORT_REAL = [f"{d}/{n}" for d, n in PLAN.datasets]
REPORT_OTHER = {f"{s}/{t}": PLAN.role_of[(s, t)] for s, t in PLAN.with_role("posenet_train", "posenet_test")}
# the PoseNet rooms' folders, from the posenet stage's targets (none when PoseNet is disabled)
REPORT_POSENET = [str(Path(f).parent) for f in TARGETS.get("posenet", []) if Path(f).name == "table2.csv"]

REPORT_INPUTS = {
    "shards_summary": res("shards/summary.csv"),
    "overlap_hist": res("shards/overlap_hist.png"),
    "overlap_npy": [res(f"overlap/{k.id}/overlap.npy") for k in REPORT_OVERLAP],
    "overlap_png": [res(f"overlap/{k.id}/overlap.png") for k in REPORT_OVERLAP],
    "train_logs": [res(f"models/siamese/{n}/train_log.csv") for n in REPORT_NETS],
    "loss_pngs": [res(f"models/siamese/{n}/loss.png") for n in REPORT_NETS],
    "imports": [res(f"datasets/{k}") for k in REPORT_REAL],  # directory outputs of import_dataset
    "meta": [res(f"descriptors/{k.id}/meta.yaml") for k in PLAN.eval_sequences()],
    "per_sequence": JOINT_PER_SEQ_FILES,
    "posenet_tables": [f"{r}/table2.csv" for r in REPORT_POSENET],
    "posenet_cdfs": [f"{r}/cdf.png" for r in REPORT_POSENET],
    "posenet_fig5s": [f"{r}/fig5.png" for r in REPORT_POSENET],
    # every other stage's final files: the report is the last job of `all`
    "everything": [f for stage, files in TARGETS.items() if stage != "report" for f in files],
}
if TARGETS.get("evaluate"):
    REPORT_INPUTS.update(fscores=res("eval/fscores.csv"), fig2=res("eval/fig2.png"), pr_png=res("eval/pr_curves.png"))
if JOINT_ENABLED:
    REPORT_INPUTS.update(coefficients=res("joint/coefficients.csv"), comparison=res("joint/model_comparison.csv"),
                         models=res("joint/models.json"))


rule write_report:
    input:
        **REPORT_INPUTS,
    output:
        report=report(res("report.md"), caption="../report/report.rst", category="Report"),
        manifest=res("manifest.tsv"),
    params:
        overlap_keys=[k.id for k in REPORT_OVERLAP],
        overlap_roles=REPORT_ROLES,
        nets=REPORT_NETS,
        import_keys=REPORT_REAL,
        other_roles=REPORT_OTHER,
        posenet_rooms=[Path(r).name for r in REPORT_POSENET],
        config=config,
        digest=slconfig.digest(config),
        root=workflow.basedir,
        bench_dir="benchmarks",
        code=code("report", "manifest"),
    log:
        log_of("write_report", "all"),
    benchmark:
        bench_of("write_report", "all")
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    conda:
        "../../envs/stats.yaml"
    script:
        "../scripts/write_report.py"


TARGETS["report"] = [res("report.md"), res("manifest.tsv")]


rule report:
    input:
        TARGETS["report"],
