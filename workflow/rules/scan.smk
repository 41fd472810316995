# scan stage (issue 23, "bring your scan"): per `scans:` entry, its mapping and query frames imported as TUM folders
# (results/scans/{scan}/map/, query/), the query depth frames relocalised in the scan fused from the mapping frames
# (results/scans/{scan}/reloc/: predictions.txt in the poses' own world frame, relocalised.txt, coarse.txt,
# baseline_nearest_icp.txt, baseline_real_only.txt or baseline_with_views.txt, baseline_posenet.txt,
# baseline_with_posenet.txt, predictions.csv, summary.json, capture.json, mesh.ply, mapping.txt)
# and the report's figures (top.png, cdf.png); with `scan.descriptor: depth_net` and `scan.finetune.enabled`, the
# depth net fine-tuned on the scan's renders first (results/scans/{scan}/net/: model.pt, train_log.csv, finetune.json).
# The refusal threshold is chosen on the mapping frames alone (leave-block-out), never on the queries.

SCAN_RUN_FILES = ("top.png", "cdf.png")


rule import_scan:
    input:
        source=lambda wc: rule_path(PLAN.scan_source(wc.scan, wc.half)),
    output:
        folder=directory(scan_file("{half}")),
    log:
        log_of("import_scan", "{scan}_{half}"),
    benchmark:
        bench_of("import_scan", "{scan}_{half}")
    wildcard_constraints:
        scan=PLAN.scan_pattern(),
        half="map|query",
    conda:
        "../../envs/geometry.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        entry=lambda wc: PLAN.scan(wc.scan),
        checks=config["checks"],
        source_files=lambda wc: source_files(
            PLAN.scan_source(wc.scan, wc.half),
            scan_format(wc.scan, wc.half),
            f"scans entry {wc.scan} ({wc.half})",
        ),
        code=code(
            "scan.source",
            "plan_scan",
            "fusion.stage",
            "io.datasets",
            "io.reader_common",
            "io.sevenscenes",
            "io.icl",
            "io.sun3d",
        )
        + code("io.tum_rgbd", "io.tum_folder", "io.sequence", "io.images", "io.poses", "io.checks", "geometry"),
    script:
        "../scripts/import_scan.py"


rule relocalise_scan:
    input:
        map=scan_file("map"),
        query=scan_file("query"),
        net=scan_net(),
        bow=scan_bow(),
    output:
        run=directory(scan_file("reloc")),
    log:
        log_of("relocalise_scan", "{scan}"),
    benchmark:
        bench_of("relocalise_scan", "{scan}")
    wildcard_constraints:
        scan=PLAN.scan_pattern(),
    conda:
        "../../envs/geometry.yaml"
    threads: 1  # the chain is one core's work a query; other jobs run beside it
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        block=config["scan"],
        checks=config["checks"],
        code=code("scan", "fusion.tsdf", "fusion.stage", "render", "depth_noise", "geometry", "blockboot", "io.poses")
        + code("io.mesh", "descriptors", "encodings")
        + (code("shards", "siamese") if scan_net() else ""),
    script:
        "../scripts/relocalise_scan.py"


rule finetune_scan_net:
    input:
        map=scan_file("map"),
        net=scan_base_net(),
    output:
        run=directory(scan_file("net")),
    log:
        log_of("finetune_scan_net", "{scan}"),
    benchmark:
        bench_of("finetune_scan_net", "{scan}")
    wildcard_constraints:
        scan=PLAN.scan_pattern(),
    conda:
        "../../envs/geometry.yaml"
    threads: 1
    resources:
        mem_mb=6000,
        runtime=30,
    params:
        block=config["scan"],
        checks=config["checks"],
        code=code("scan.finetune"),
    script:
        "../scripts/finetune_scan_net.py"


rule plot_scan:
    input:
        run=scan_file("reloc"),
        map=scan_file("map"),
    output:
        top=report(
            scan_file("top.png"),
            caption="../report/scan_top.rst",
            category="Scan",
            labels={"scan": "{scan}", "figure": "top-down view"},
        ),
        cdf=report(
            scan_file("cdf.png"),
            caption="../report/scan_cdf.rst",
            category="Scan",
            labels={"scan": "{scan}", "figure": "error CDF"},
        ),
    log:
        log_of("plot_scan", "{scan}"),
    benchmark:
        bench_of("plot_scan", "{scan}")
    wildcard_constraints:
        scan=PLAN.scan_pattern(),
    conda:
        "../../envs/geometry.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,
    params:
        code=code("scan.figures", "io.poses"),
    script:
        "../scripts/plot_scan.py"


TARGETS["scan"] = [scan_file(f, s) for s in PLAN.scans() for f in ("reloc", *SCAN_RUN_FILES)]


rule scan:
    input:
        stage_targets("scan"),
