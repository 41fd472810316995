# datasets stage: real RGB-D sequences (config `datasets:`) imported as TUM folders results/datasets/{dataset}/{sequence}/
# (positive fy, z-depth 5000 = 1 m, camera.yaml, gravity.txt when the dataset knows it, import.yaml). The source is
# the entry's `path` under `data_root` (a missing folder is a clear error naming data_root); nothing from results/
# goes in. Options a format's reader does not take fail at start-up, not halfway through a run.

from synthloc.io import datasets as sl_datasets


rule import_dataset:
    input:
        source=lambda wc: rule_path(sl_datasets.source_folder(PLAN, wc.dataset, wc.sequence)),
    output:
        folder=report(
            directory(dataset_dir()),
            patterns=["{name,import}.yaml"],
            caption="../report/dataset_import.rst",
            category="Datasets",
            subcategory="{dataset}/{sequence}",
        ),
    log:
        log_of("import_dataset", "{dataset}/{sequence}"),
    benchmark:
        bench_of("import_dataset", "{dataset}/{sequence}")
    conda:
        "../../envs/geometry.yaml"
    threads: workflow.cores
    resources:
        mem_mb=1500,
        runtime=30,
    params:
        entry=lambda wc: {k: v for k, v in PLAN.dataset(wc.dataset, wc.sequence).items() if k != "roles"},
        checks=config["checks"],
        # the source's file list, sizes and mtimes: a frame changed in place re-imports the sequence
        source_files=lambda wc: source_files(
            sl_datasets.source_folder(PLAN, wc.dataset, wc.sequence),
            PLAN.dataset(wc.dataset, wc.sequence)["format"],
            f"datasets entry {wc.dataset}/{wc.sequence}",
        ),
        code=code(
            "io.datasets",
            "io.checks",
            "io.reader_common",
            "io.sevenscenes",
            "io.icl",
            "io.sun3d",
            "io.tum_rgbd",
            "io.tum_folder",
            "io.sequence",
            "io.images",
            "io.poses",
            "geometry",
        ),
    script:
        "../scripts/import_dataset.py"


TARGETS["datasets"] = [dataset_dir(f"{d}/{n}") for d, n in PLAN.datasets]


rule datasets:
    input:
        stage_targets("datasets"),
