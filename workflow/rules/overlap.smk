# overlap stage: ground-truth 3D point overlap of all frame pairs (paper 3.2) of every sequence that Siamese
# training, calibration or evaluation uses, synthetic (render/.../on) or real (datasets/...), from noise-free depth.

OVERLAP_FILES = (overlap_contract.NAME, "pairs.parquet", "overlap.png")


rule compute_overlap:
    input:
        seq=seq_dir_of,
    output:
        overlap=overlap_file(),
        pairs=overlap_file("pairs.parquet"),
        plot=report(
            overlap_file("overlap.png"),
            caption="../report/overlap.rst",
            category="Overlap",
            subcategory="{dataset}/{sequence}",
        ),
    log:
        log_of("compute_overlap", "{dataset}/{sequence}"),
    benchmark:
        bench_of("compute_overlap", "{dataset}/{sequence}")
    conda:
        "../../envs/geometry.yaml"
    threads: workflow.cores
    resources:
        mem_mb=4000,
        runtime=lambda wc: 120 if config["overlap"]["method"] == "exact" else 15,
    params:
        stride=config["overlap"]["stride"],
        max_depth=config["overlap"]["max_depth"],
        eps=config["overlap"]["eps"],
        method=config["overlap"]["method"],
        voxel_fraction=config["overlap"]["voxel_fraction"],
        checks=config["checks"],
        code=code("overlap", "io.checks", "geometry", "io.tum_folder", "io.sequence", "io.images", "io.poses"),
    script:
        "../scripts/compute_overlap.py"


# the fast method's error on this run's own data (the report quotes it): 24 frames of the first sequence that
# chooses the revisit gap (calibration or validation; never an evaluation one), both methods at the run's settings
ACCURACY_SEQ = PLAN.accuracy_sequence()


rule check_overlap_accuracy:
    input:
        seq=seq_dir(ACCURACY_SEQ.dataset, ACCURACY_SEQ.sequence) if ACCURACY_SEQ else [],
    output:
        table=report(
            overlap_accuracy_file(),
            caption="../report/overlap_accuracy.rst",
            category="Overlap",
            subcategory="fast vs exact",
        ),
    log:
        log_of("check_overlap_accuracy", "all"),
    benchmark:
        bench_of("check_overlap_accuracy", "all")
    conda:
        "../../envs/geometry.yaml"
    threads: workflow.cores
    resources:
        mem_mb=3000,
        runtime=15,
    params:
        n_frames=24,
        stride=config["overlap"]["stride"],
        max_depth=config["overlap"]["max_depth"],
        eps=config["overlap"]["eps"],
        voxel_fraction=config["overlap"]["voxel_fraction"],
        code=code("overlap_accuracy", "geometry", "io.tum_folder", "io.sequence", "io.images", "io.poses"),
    script:
        "../scripts/check_overlap_accuracy.py"


TARGETS["overlap"] = [overlap_file(f, k) for k in PLAN.overlap_sequences() for f in OVERLAP_FILES] + (
    [overlap_accuracy_file()] if ACCURACY_SEQ else []
)


rule overlap:
    input:
        stage_targets("overlap"),
