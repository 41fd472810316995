# previews stage: figures for the HTML report (`snakemake --report`) of the stages whose outputs are folders or
# arrays: a contact sheet (colour, depth, HHA of four frames) of every rendered and imported sequence, and every
# evaluated sequence's descriptor distance matrices beside its overlap. `all` builds them; no rule reads them.

PREVIEW_SEQS = [(render_dir(s, t, l), f"{s}/{t} ({l})", "Render", f"{s}/{t}") for s, t, l in PLAN.renders()]
PREVIEW_SEQS += [(dataset_dir(f"{d}/{n}"), f"{d}/{n}", "Datasets", f"{d}/{n}") for d, n in PLAN.datasets]
PREVIEW_CAPTIONS = {"Render": "../report/render_preview.rst", "Datasets": "../report/dataset_preview.rst"}
DISTANCE_SEQS = PLAN.descriptor_sequences()
DISTANCE_METHODS = PLAN.descriptor_files()  # method -> descriptor file stem


rule preview_sequences:
    input:
        seqs=[folder for folder, _, _, _ in PREVIEW_SEQS],
    output:
        pngs=[
            report(f"{folder}_preview.png", caption=PREVIEW_CAPTIONS[cat], category=cat, subcategory=sub)
            for folder, _, cat, sub in PREVIEW_SEQS
        ],
    log:
        log_of("preview_sequences", "all"),
    benchmark:
        bench_of("preview_sequences", "all")
    conda:
        "../../envs/geometry.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    params:
        titles=[title for _, title, _, _ in PREVIEW_SEQS],
        code=code("previews", "encodings", "io.tum_folder", "io.images"),
    script:
        "../scripts/preview_sequences.py"


rule plot_descriptor_distances:
    input:
        overlap=[overlap_file(k=k) for k in DISTANCE_SEQS],
        descriptors=[descriptor_file(f"{stem}.npy", k) for k in DISTANCE_SEQS for stem in DISTANCE_METHODS.values()],
    output:
        pngs=[
            report(
                descriptor_file("distances.png", k),
                caption="../report/descriptor_distances.rst",
                category="Descriptors",
                subcategory=k.id,
            )
            for k in DISTANCE_SEQS
        ],
    log:
        log_of("plot_descriptor_distances", "all"),
    benchmark:
        bench_of("plot_descriptor_distances", "all")
    conda:
        "../../envs/stats.yaml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    params:
        sequences=[k.id for k in DISTANCE_SEQS],
        methods=list(DISTANCE_METHODS),
        code=code("distance_figures", "pairs"),
    script:
        "../scripts/plot_descriptor_distances.py"


TARGETS["previews"] = [f"{folder}_preview.png" for folder, _, _, _ in PREVIEW_SEQS] + [
    descriptor_file("distances.png", k) for k in DISTANCE_SEQS
]


rule previews:
    input:
        stage_targets("previews"),
