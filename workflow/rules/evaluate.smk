# evaluate stage: place recognition that tells a useful method from a trivial one (Sizikova et al. 2016, section 4
# and Fig. 2, plus a revisit protocol): Depth, Depth-untrained, HHA-thumbnail, Thumbnail, Intensity, ORB-BoW,
# Time and the joint models (their I term the intensity that joint.intensity names) on every evaluation and
# calibration sequence, with moving-block bootstrap intervals over frames and paired differences, at the revisit
# gap of revisit_gap.smk.

EVAL_SEQS = PLAN.descriptor_sequences()
EVAL_METHODS = PLAN.descriptor_files()  # method -> descriptor file stem


EVAL_INPUTS = {m: [descriptor_file(f"{stem}.npy", k) for k in EVAL_SEQS] for m, stem in EVAL_METHODS.items()}
EVAL_INPUTS.update(
    meta=[descriptor_file(DESCRIPTOR_META, k) for k in EVAL_SEQS],
    frames=[descriptor_file(DESCRIPTOR_FRAMES, k) for k in EVAL_SEQS],
    overlap=[overlap_file(k=k) for k in EVAL_SEQS],
    seqs=[seq_dir(k.dataset, k.sequence) for k in EVAL_SEQS],
    gap=revisit_gap_file(),
)
if PLAN.joint_enabled():
    EVAL_INPUTS["models"] = joint_models_file()
EVAL_FILES = {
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


rule evaluate_place_recognition:
    input:
        **EVAL_INPUTS,
    output:
        fscores=report(
            eval_file("fscores.csv"),
            caption="../report/fscores.rst",
            category="Place recognition",
            subcategory="tables",
        ),
        differences=report(
            eval_file("differences.csv"),
            caption="../report/differences.rst",
            category="Place recognition",
            subcategory="tables",
        ),
        summary=report(
            eval_file("summary.csv"),
            caption="../report/eval_summary.rst",
            category="Place recognition",
            subcategory="tables",
        ),
        gap_curve=eval_file("gap_curve.csv"),
        pr=eval_file("pr_curves.csv"),
        pr_png=report(
            eval_file("pr_curves.png"),
            caption="../report/pr_curves.rst",
            category="Place recognition",
            subcategory="figures",
        ),
        fig2=report(
            eval_file("fig2.png"), caption="../report/fig2.rst", category="Place recognition", subcategory="figures"
        ),
        fig2_all=report(
            eval_file("fig2_all_pairs.png"),
            caption="../report/fig2_all_pairs.rst",
            category="Place recognition",
            subcategory="figures",
        ),
        gap_png=report(
            eval_file("gap_curve.png"),
            caption="../report/gap_curve.rst",
            category="Place recognition",
            subcategory="figures",
        ),
    log:
        log_of("evaluate_place_recognition", "all"),
    benchmark:
        bench_of("evaluate_place_recognition", "all")
    conda:
        "../../envs/stats.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=15,
    params:
        sequences=[k.id for k in EVAL_SEQS],
        roles=[PLAN.eval_role(k.id) for k in EVAL_SEQS],
        kinds=[PLAN.kind_of(k) for k in EVAL_SEQS],
        methods=list(EVAL_METHODS),
        eval=config["eval"],
        seed=config["seed"],
        code=code("evaluate", "metrics", "blockboot", "protocols", "eval_figures", "joint", "pairs", "schema"),
    script:
        "../scripts/evaluate_place_recognition.py"


TARGETS["evaluate"] = [eval_file(f) for f in EVAL_FILES.values()] if EVAL_SEQS else []


rule evaluate:
    input:
        stage_targets("evaluate"),
