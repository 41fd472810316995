# shards stage: per-sequence frame arrays (HHA / RGB at the Siamese input size, memory-mapped by training and
# descriptor extraction) and the balanced pair shards of the siamese_train / siamese_val trajectories (hard
# negatives, positives more than the revisit gap apart; both splits drawn the same way).


rule encode_frames:
    input:
        seq=seq_dir_of,
    output:
        frames=frames_file(ext="npy"),
        info=frames_file(ext="json"),
    log:
        log_of("encode_frames", "{dataset}/{sequence}/{modality}"),
    benchmark:
        bench_of("encode_frames", "{dataset}/{sequence}/{modality}")
    wildcard_constraints:
        modality="hha|rgb",
    conda:
        "../../envs/learning.yaml"
    threads: workflow.cores
    resources:
        mem_mb=2000,
        runtime=15,
    params:
        size=config["siamese"]["input_size"],
        code=code("encode_frames", "encodings", "io"),
    script:
        "../scripts/encode_frames.py"


rule build_shards:
    input:
        train=[overlap_file(k=k) for k in PLAN.siamese_train()],
        val=[overlap_file(k=k) for k in PLAN.siamese_val()],
        # the cameras (timestamps for the positives' time gap, poses for the hard negatives)
        train_seqs=[seq_dir(k.dataset, k.sequence) for k in PLAN.siamese_train()],
        val_seqs=[seq_dir(k.dataset, k.sequence) for k in PLAN.siamese_val()],
        # the evaluation's revisit gap (calibration and validation sequences) when positive_min_gap_s is null
        gap=[revisit_gap_file()] if PLAN.shards_use_revisit_gap() else [],
    output:
        train=directory(shard_file("pairs/train")),
        val=directory(shard_file("pairs/val")),
        summary=report(
            shard_file("summary.csv"), caption="../report/shards.rst", category="Siamese", subcategory="training pairs"
        ),
        hist=report(
            shard_file("overlap_hist.png"),
            caption="../report/shards.rst",
            category="Siamese",
            subcategory="training pairs",
        ),
    log:
        log_of("build_shards", "all"),
    benchmark:
        bench_of("build_shards", "all")
    conda:
        "../../envs/learning.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,
    params:
        train_ids=[k.id for k in PLAN.siamese_train()],
        val_ids=[k.id for k in PLAN.siamese_val()],
        threshold=config["siamese"]["positive_overlap"],
        eval_positive=config["eval"]["positive_overlap"],
        seed=config["seed"],
        shards=config["shards"],
        code=code("shards", "pair_sampling", "protocols", "io.tum_folder"),
    script:
        "../scripts/build_shards.py"


# RGB frames are needed only when the intensity descriptor is the RGB-trained Siamese net (no Places weights)
TARGETS["shards"] = (
    [frames_file(m, k=k) for k in PLAN.frame_keys() for m in PLAN.frame_modalities()]
    + [shard_file("pairs/train"), shard_file("pairs/val"), shard_file("summary.csv"), shard_file("overlap_hist.png")]
    if PLAN.siamese_enabled()
    else []
)


rule shards:
    input:
        stage_targets("shards"),
