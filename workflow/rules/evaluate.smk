# evaluate stage: best-F-score place recognition (Sizikova et al. 2016, section 4 and Fig. 2) of Depth,
# Intensity, a learning-free thumbnail baseline and the joint models, on every evaluation and calibration sequence.

EVAL_SEQS = PLAN.descriptor_sequences()
EVAL_INPUTS = {m: [descriptor_file(f"{m}.npy", k) for k in EVAL_SEQS] for m in ("depth", "intensity", "thumbnail")}
EVAL_INPUTS["meta"] = [descriptor_file("meta.yaml", k) for k in EVAL_SEQS]
EVAL_INPUTS["overlap"] = [overlap_file(k=k) for k in EVAL_SEQS]
if PLAN.joint_enabled():
    EVAL_INPUTS["models"] = res("joint/models.json")


rule evaluate_place_recognition:
    input:
        **EVAL_INPUTS,
    output:
        fscores=report(res("eval/fscores.csv"), caption="../report/fscores.rst", category="Place recognition"),
        pr=res("eval/pr_curves.csv"),
        pr_png=report(res("eval/pr_curves.png"), caption="../report/pr_curves.rst", category="Place recognition"),
        fig2=report(res("eval/fig2.png"), caption="../report/fig2.rst", category="Place recognition"),
    log:
        log_of("evaluate_place_recognition", "all"),
    benchmark:
        bench_of("evaluate_place_recognition", "all")
    conda:
        "../../envs/stats.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        sequences=[k.id for k in EVAL_SEQS],
        roles=[PLAN.eval_role(k.id) for k in EVAL_SEQS],
        positive_overlap=config["eval"]["positive_overlap"],
        thresholds=config["eval"]["thresholds"],
        exclude_window=config["eval"]["exclude_window"],
        n_bootstrap=config["eval"]["n_bootstrap"],
        ci=config["eval"]["ci"],
        recall_at=config["eval"]["recall_at"],
        seed=config["seed"],
        code=code("evaluate", "joint", "pairs"),
    script:
        "../scripts/evaluate_place_recognition.py"


TARGETS["evaluate"] = (
    [res(f"eval/{f}") for f in ("fscores.csv", "pr_curves.csv", "pr_curves.png", "fig2.png")] if EVAL_SEQS else []
)


rule evaluate:
    input:
        stage_targets("evaluate"),
