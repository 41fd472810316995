# joint stage: the joint depth-intensity model O ~ f(D, I) of Sizikova et al. (2016, section 3.4), fitted by OLS
# and by an MM-estimator on balanced bootstrap samples of the calibration pairs. One job per model (an MM fit
# takes about 1 s, so the models run in parallel), then one job collects the tables and the mean coefficients.

from synthloc import joint as sljoint

try:
    JOINT_MODELS = sljoint.model_set(config["joint"]["models"], config["joint"]["eval_models"])
except SynthlocError as e:
    sys.exit(f"synthloc: invalid configuration: {e}")
JOINT_CAL = PLAN.sequences("calibration")
JOINT_ENABLED = bool(JOINT_CAL)
# minutes for one model's bootstrap fits: ~1.5 s per MM fit of 2,000 pairs on a loaded core, plus margin
JOINT_RUNTIME = 5 + int(config["joint"]["n_bootstrap"] * 1.5 * config["joint"]["bootstrap_pairs"] / 2000 / 60)


rule fit_joint_model:
    input:
        depth=[res(f"descriptors/{k.id}/depth.npy") for k in JOINT_CAL],
        intensity=[res(f"descriptors/{k.id}/intensity.npy") for k in JOINT_CAL],
        overlap=[res(f"overlap/{k.id}/overlap.npy") for k in JOINT_CAL],
    output:
        fits=res("joint/fits/{model}.csv"),
    wildcard_constraints:
        model="|".join(JOINT_MODELS) or "NONE",
    params:
        formula=lambda wc: JOINT_MODELS[wc.model].text,
        sequences=[k.id for k in JOINT_CAL],
        n_bootstrap=config["joint"]["n_bootstrap"],
        bootstrap_pairs=config["joint"]["bootstrap_pairs"],
        positive_overlap=config["eval"]["positive_overlap"],
        efficiency=config["joint"]["efficiency"],
        breakdown_point=config["joint"]["breakdown_point"],
        seed=config["seed"],
        code=code("joint"),
    log:
        log_of("fit_joint_model", "{model}"),
    benchmark:
        bench_of("fit_joint_model", "{model}")
    threads: 1
    resources:
        mem_mb=1500,
        runtime=JOINT_RUNTIME,
    conda:
        "../../envs/stats.yaml"
    script:
        "../scripts/fit_joint_model.py"


rule summarise_joint:
    input:
        fits=[res(f"joint/fits/{slug}.csv") for slug in JOINT_MODELS],
    output:
        coefficients=report(res("joint/coefficients.csv"), caption="../report/coefficients.rst",
                            category="Joint model"),
        comparison=report(res("joint/model_comparison.csv"), caption="../report/model_comparison.rst",
                          category="Joint model"),
        models=res("joint/models.json"),
    params:
        eval_models=config["joint"]["eval_models"],
        alpha=config["joint"]["alpha"],
        ci=config["joint"]["ci"],
        efficiency=config["joint"]["efficiency"],
        breakdown_point=config["joint"]["breakdown_point"],
        n_bootstrap=config["joint"]["n_bootstrap"],
        bootstrap_pairs=config["joint"]["bootstrap_pairs"],
        positive_overlap=config["eval"]["positive_overlap"],
        seed=config["seed"],
        sequences=[k.id for k in JOINT_CAL],
        code=code("joint"),
    log:
        log_of("summarise_joint", "all"),
    benchmark:
        bench_of("summarise_joint", "all")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    conda:
        "../../envs/stats.yaml"
    script:
        "../scripts/summarise_joint.py"


# Diagnostic: the same model comparison refitted on each evaluated sequence alone (how much D and I explain of
# overlap varies from room to room; the calibration fit above is one sequence's answer). Not used for scoring.
JOINT_PER_SEQ = PLAN.eval_sequences() if config["joint"]["per_sequence_bootstrap"] > 0 else []
JOINT_PER_SEQ_ROLE = {k.id: "calibration" if k in JOINT_CAL else "evaluation" for k in JOINT_PER_SEQ}


rule fit_joint_per_sequence:
    input:
        depth=res("descriptors/{dataset}/{sequence}/depth.npy"),
        intensity=res("descriptors/{dataset}/{sequence}/intensity.npy"),
        overlap=res("overlap/{dataset}/{sequence}/overlap.npy"),
    output:
        table=res("joint/per_sequence/{dataset}/{sequence}.csv"),
    params:
        role=lambda wc: JOINT_PER_SEQ_ROLE.get(f"{wc.dataset}/{wc.sequence}", "evaluation"),
        models=list(JOINT_MODELS[m].text for m in JOINT_MODELS),
        n_bootstrap=config["joint"]["per_sequence_bootstrap"],
        bootstrap_pairs=config["joint"]["bootstrap_pairs"],
        positive_overlap=config["eval"]["positive_overlap"],
        efficiency=config["joint"]["efficiency"],
        breakdown_point=config["joint"]["breakdown_point"],
        seed=config["seed"],
        code=code("joint"),
    log:
        log_of("fit_joint_per_sequence", "{dataset}/{sequence}"),
    benchmark:
        bench_of("fit_joint_per_sequence", "{dataset}/{sequence}")
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5 + int(config["joint"]["per_sequence_bootstrap"] * len(JOINT_MODELS) * 1.5
                        * config["joint"]["bootstrap_pairs"] / 2000 / 60),
    conda:
        "../../envs/stats.yaml"
    script:
        "../scripts/fit_joint_per_sequence.py"


# Without a calibration sequence there is nothing to fit: evaluation then scores the single modalities only.
JOINT_PER_SEQ_FILES = [res(f"joint/per_sequence/{k.id}.csv") for k in JOINT_PER_SEQ]
TARGETS["joint"] = ([res(f"joint/{f}") for f in ("coefficients.csv", "model_comparison.csv", "models.json")]
                    if JOINT_ENABLED else []) + JOINT_PER_SEQ_FILES


rule joint:
    input:
        TARGETS["joint"],
