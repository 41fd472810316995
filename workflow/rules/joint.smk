# joint stage: the joint depth-intensity model O ~ f(D, I) of Sizikova et al. (2016, section 3.4), fitted by OLS
# and by an MM-estimator on balanced bootstrap samples of the pooled pairs of every calibration sequence. One job
# per model (all its bootstrap fits vectorised, a few seconds), then one job collects the tables, the mean
# coefficients and where each model's prediction rises with a distance (joint.monotone).

from synthloc.joint import per_sequence as sl_per_sequence

try:
    JOINT_MODELS = PLAN.joint_models()
    sl_per_sequence.check_monotone(config["joint"], JOINT_MODELS)
except SynthlocError as e:
    fail(e)
JOINT_CAL = PLAN.calibration()
# the I term's descriptor file (joint.intensity): intensity.npy, or intensity_imagenet.npy (Intensity-ImageNet)
JOINT_I = f"{PLAN.joint_intensity()}.npy"


rule fit_joint_model:
    input:
        depth=[descriptor_file("depth.npy", k) for k in JOINT_CAL],
        intensity=[descriptor_file(JOINT_I, k) for k in JOINT_CAL],
        overlap=[overlap_file(k=k) for k in JOINT_CAL],
        frames=[descriptor_file(DESCRIPTOR_FRAMES, k) for k in JOINT_CAL],
        gap=revisit_gap_file(),
    output:
        fits=joint_file("fits/{model}.csv"),
    log:
        log_of("fit_joint_model", "{model}"),
    benchmark:
        bench_of("fit_joint_model", "{model}")
    wildcard_constraints:
        model="|".join(JOINT_MODELS) or "NONE",
    conda:
        "../../envs/stats.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=PLAN.joint_runtime_min(config["joint"]["n_bootstrap"]),
    params:
        formula=lambda wc: JOINT_MODELS[wc.model].text,
        sequences=[k.id for k in JOINT_CAL],
        n_bootstrap=config["joint"]["n_bootstrap"],
        bootstrap_pairs=config["joint"]["bootstrap_pairs"],
        positive_overlap=config["eval"]["positive_overlap"],
        efficiency=config["joint"]["efficiency"],
        breakdown_point=config["joint"]["breakdown_point"],
        block_s=config["eval"]["block_s"],
        seed=config["seed"],
        code=code("joint", "pairs", "blockboot"),
    script:
        "../scripts/fit_joint_model.py"


rule summarise_joint:
    input:
        fits=[joint_file(f"fits/{slug}.csv") for slug in JOINT_MODELS],
        depth=[descriptor_file("depth.npy", k) for k in JOINT_CAL],
        intensity=[descriptor_file(JOINT_I, k) for k in JOINT_CAL],
        overlap=[overlap_file(k=k) for k in JOINT_CAL],
        frames=[descriptor_file(DESCRIPTOR_FRAMES, k) for k in JOINT_CAL],
        gap=revisit_gap_file(),
    output:
        coefficients=report(
            joint_file("coefficients.csv"),
            caption="../report/coefficients.rst",
            category="Joint",
            subcategory="calibration fit",
        ),
        comparison=report(
            joint_file("model_comparison.csv"),
            caption="../report/model_comparison.rst",
            category="Joint",
            subcategory="calibration fit",
        ),
        models=report(
            joint_models_file(), caption="../report/models.rst", category="Joint", subcategory="calibration fit"
        ),
        slopes=report(
            joint_file("slopes.csv"), caption="../report/slopes.rst", category="Joint", subcategory="calibration fit"
        ),
    log:
        log_of("summarise_joint", "all"),
    benchmark:
        bench_of("summarise_joint", "all")
    conda:
        "../../envs/stats.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        eval_models=config["joint"]["eval_models"],
        intensity=PLAN.joint_intensity(),
        alpha=config["joint"]["alpha"],
        ci=config["joint"]["ci"],
        efficiency=config["joint"]["efficiency"],
        breakdown_point=config["joint"]["breakdown_point"],
        n_bootstrap=config["joint"]["n_bootstrap"],
        bootstrap_pairs=config["joint"]["bootstrap_pairs"],
        positive_overlap=config["eval"]["positive_overlap"],
        seed=config["seed"],
        sequences=[k.id for k in JOINT_CAL],
        block_s=config["eval"]["block_s"],
        monotone=config["joint"]["monotone"],
        monotone_tolerance=config["joint"]["monotone_tolerance"],
        code=code("joint", "pairs", "blockboot"),
    script:
        "../scripts/summarise_joint.py"


# Diagnostic: the same model comparison refitted on each evaluated sequence alone (how much D and I explain of
# overlap varies from room to room), beside the calibrated coefficients' out-of-sample R^2 on the same samples
# and the share of the sequence's pairs on which their prediction rises with a distance. Not used for scoring.


rule fit_joint_per_sequence:
    input:
        depth=descriptor_file("depth.npy"),
        intensity=descriptor_file(JOINT_I),
        overlap=overlap_file(),
        frames=descriptor_file(DESCRIPTOR_FRAMES),
        gap=revisit_gap_file(),
        coefficients=[joint_file("coefficients.csv")] if PLAN.joint_enabled() else [],
    output:
        table=report(
            per_sequence_file(), caption="../report/per_sequence.rst", category="Joint", subcategory="per sequence"
        ),
    log:
        log_of("fit_joint_per_sequence", "{dataset}/{sequence}"),
    benchmark:
        bench_of("fit_joint_per_sequence", "{dataset}/{sequence}")
    conda:
        "../../envs/stats.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=PLAN.joint_runtime_min(config["joint"]["per_sequence_bootstrap"] * len(JOINT_MODELS)),
    params:
        role=lambda wc: PLAN.eval_role(f"{wc.dataset}/{wc.sequence}"),
        models=list(JOINT_MODELS[m].text for m in JOINT_MODELS),
        n_bootstrap=config["joint"]["per_sequence_bootstrap"],
        bootstrap_pairs=config["joint"]["bootstrap_pairs"],
        positive_overlap=config["eval"]["positive_overlap"],
        efficiency=config["joint"]["efficiency"],
        breakdown_point=config["joint"]["breakdown_point"],
        block_s=config["eval"]["block_s"],
        seed=config["seed"],
        code=code("joint", "pairs", "blockboot"),
    script:
        "../scripts/fit_joint_per_sequence.py"


# Without a calibration sequence there is nothing to fit: evaluation then scores the single modalities only.
TARGETS["joint"] = [
    *(
        [joint_file(f) for f in ("coefficients.csv", "model_comparison.csv", "slopes.csv")] + [joint_models_file()]
        if PLAN.joint_enabled()
        else []
    )
] + [per_sequence_file(k) for k in PLAN.joint_per_sequence()]


rule joint:
    input:
        stage_targets("joint"),
