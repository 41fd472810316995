# descriptors stage: per-frame depth (Siamese fc6 on HHA), intensity (Places AlexNet fc6 when
# intensity.weights names a file, else the RGB Siamese net) and the baselines' descriptors (Depth-untrained,
# HHA-thumbnail, grey thumbnail, ORB-BoW with a vocabulary learnt on the Siamese training trajectories' RGB, and
# Intensity-ImageNet when descriptors.imagenet) of every evaluated sequence.

from synthloc.descriptors import ALL_METHODS as DESCRIPTOR_METHODS
from synthloc.bow import BOW_VOCABULARY
from synthloc.plan import descriptor_inputs

# Intensity-ImageNet (descriptors.imagenet): an output, and the wheel's weights an input, only when asked for
IMAGENET_OUTPUT = (
    {"intensity_imagenet": descriptor_file("intensity_imagenet.npy")} if PLAN.imagenet_descriptor() else {}
)


rule train_bow:
    input:
        seqs=[seq_dir(k.dataset, k.sequence) for k in PLAN.siamese_train()],
    output:
        vocabulary=res(BOW_VOCABULARY),
    log:
        log_of("train_bow", "vocabulary"),
    benchmark:
        bench_of("train_bow", "vocabulary")
    conda:
        "../../envs/learning.yaml"
    threads: workflow.cores
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        words=config["baselines"]["bow_words"],
        features=config["baselines"]["bow_features"],
        max_descriptors=config["baselines"]["bow_max_descriptors"],
        seed=config["seed"],
        code=code("bow", "io", "utils"),
    script:
        "../scripts/train_bow.py"


rule extract_descriptors:
    input:
        unpack(
            lambda wc: descriptor_inputs(
                f"{wc.dataset}/{wc.sequence}",
                seq_dir(wc.dataset, wc.sequence),
                R,
                *rule_paths(PLAN.places_files()),
                baselines=True,
                imagenet=PLAN.imagenet_descriptor(),
            )
        ),
    output:
        **IMAGENET_OUTPUT,
        depth=descriptor_file("depth.npy"),
        intensity=descriptor_file("intensity.npy"),
        thumbnail=descriptor_file("thumbnail.npy"),
        depth_untrained=descriptor_file("depth_untrained.npy"),
        hha_thumbnail=descriptor_file("hha_thumbnail.npy"),
        orb_bow=descriptor_file("orb_bow.npy"),
        frames=descriptor_file(DESCRIPTOR_FRAMES),
        meta=descriptor_file(DESCRIPTOR_META),
    log:
        log_of("extract_descriptors", "{dataset}/{sequence}"),
    benchmark:
        bench_of("extract_descriptors", "{dataset}/{sequence}")
    conda:
        "../../envs/learning.yaml"
    threads: workflow.cores
    resources:
        mem_mb=3000,
        runtime=10,
    params:
        layer=config["descriptors"]["layer"],
        l2=config["descriptors"]["l2_normalise"],
        batch_size=config["descriptors"]["batch_size"],
        device=config["device"],
        layout=config["intensity"]["layout"],
        allow_pickle=config["intensity"]["allow_pickle"],
        hha_thumbnail_size=config["baselines"]["hha_thumbnail_size"],
        code=code("descriptors", "siamese", "shards", "nets", "io", "schema", "bow", "precision"),
    script:
        "../scripts/extract_descriptors.py"


TARGETS["descriptors"] = [
    descriptor_file(f, k)
    for k in PLAN.descriptor_sequences()
    for f in [f"{m}.npy" for m in DESCRIPTOR_METHODS if m != "intensity_imagenet" or IMAGENET_OUTPUT]
    + [DESCRIPTOR_FRAMES, DESCRIPTOR_META]
]


rule descriptors:
    input:
        stage_targets("descriptors"),
