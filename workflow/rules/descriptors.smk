# descriptors stage: per-frame depth (Siamese fc6 on HHA), intensity (Places AlexNet fc6 when
# intensity.weights names a file, else the RGB Siamese net) and thumbnail descriptors of every evaluated sequence.

from synthloc.descriptors import METHODS as DESCRIPTOR_METHODS
from synthloc.descriptors import rule_inputs as descriptor_inputs


rule extract_descriptors:
    input:
        unpack(
            lambda wc: descriptor_inputs(
                f"{wc.dataset}/{wc.sequence}", seq_dir(wc.dataset, wc.sequence), R, *PLAN.places_files()
            )
        ),
    output:
        depth=descriptor_file("depth.npy"),
        intensity=descriptor_file("intensity.npy"),
        thumbnail=descriptor_file("thumbnail.npy"),
        frames=descriptor_file("frames.csv"),
        meta=descriptor_file("meta.yaml"),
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
        code=code("descriptors", "siamese", "shards", "nets", "io", "schema"),
    script:
        "../scripts/extract_descriptors.py"


TARGETS["descriptors"] = [
    descriptor_file(f, k)
    for k in PLAN.descriptor_sequences()
    for f in [f"{m}.npy" for m in DESCRIPTOR_METHODS] + ["frames.csv", "meta.yaml"]
]


rule descriptors:
    input:
        stage_targets("descriptors"),
