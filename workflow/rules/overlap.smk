# overlap stage: ground-truth 3D point overlap of all frame pairs (paper 3.2) of every sequence that Siamese
# training, calibration or evaluation uses, synthetic (render/.../on) or real (datasets/...), from noise-free depth.

OVERLAP_FILES = ("overlap.npy", "pairs.parquet", "overlap.png")


rule compute_overlap:
    input:
        seq=seq_dir_of,
    output:
        overlap=overlap_file("overlap.npy"),
        pairs=overlap_file("pairs.parquet"),
        plot=overlap_file("overlap.png"),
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
        code=code("overlap", "checks", "geometry", "io.tum_folder", "io.sequence", "io.images", "io.poses"),
    script:
        "../scripts/compute_overlap.py"


TARGETS["overlap"] = [overlap_file(f, k) for k in PLAN.overlap_sequences() for f in OVERLAP_FILES]


rule overlap:
    input:
        stage_targets("overlap"),
