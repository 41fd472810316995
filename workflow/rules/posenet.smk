# posenet stage (Li et al. 2016): per room and input, encode the training (lights on) frames and every test set's
# frames once, train a GoogLeNet PoseNet, predict each test set; per test set score it beside the nearest-neighbour
# and mean-pose baselines (block-bootstrap intervals); one summary per room writes Table II (every test set), the
# error CDFs and Fig. 5. Independent of the Siamese branch.
#
# Rooms: the synthetic `posenet.scene`, or each `posenet.rooms` entry (its posenet_train trajectories; its test
# sets: the posenet_test ring, the extrapolation poses, a fused room's held-out real frames, TUM folders of real
# frames; its inputs), plus every real dataset whose `datasets:` entries name both posenet_train and posenet_test
# sequences (the room is then the dataset name).

from synthloc.contracts.posenet import EXTRAPOLATION_TRAJ
from synthloc.utils import stable_seed

PN = config["posenet"]
PN_INPUTS = PLAN.posenet_inputs()  # every room's (a room trains on its own, pn_inputs)
# one small-network job per core by default (two OpenMP threads of a tiny net gain little, and lose badly when
# the cores are shared); `posenet.threads: null` gives each job all of Snakemake's cores
PN_THREADS = PN["threads"] or workflow.cores

POSENET_ROOMS = posenet_rooms()
PN_SETS = list(dict.fromkeys(s for room in POSENET_ROOMS.values() for s in room["tests"])) or ["none"]
PN_SET_RE = "|".join(PN_SETS)


rule plan_posenet_extrapolation:
    input:
        scene=scene_file("scene.yaml"),
        free=scene_file("free_space.png"),
        train=lambda wc: PLAN.posenet_training_poses(R, wc.scene),
    output:
        groundtruth=trajectory_file("groundtruth.txt", traj=EXTRAPOLATION_TRAJ),
        info=trajectory_file("extrapolation.json", traj=EXTRAPOLATION_TRAJ),
    log:
        log_of("plan_posenet_extrapolation", "{scene}"),
    benchmark:
        bench_of("plan_posenet_extrapolation", "{scene}")
    conda:
        "../../envs/geometry.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        settings=PLAN.trajectory_settings(),
        min_m=PN["extrapolation_min_m"],
        frames=PN["extrapolation_frames"],
        height=PN["extrapolation_height"],
        seed=lambda wc: stable_seed(config["seed"], "posenet_extrapolation", wc.scene),
        code=code(
            "posenet.extrapolation",
            "trajectories",
            "schema",
            "scenes.free_space",
            "scenes.scene_file",
            "io.poses",
            "geometry",
        ),
    script:
        "../scripts/plan_posenet_extrapolation.py"


rule encode_posenet:
    input:
        seqs=pn_split_folders,
        # real frames posed in the scene mesh's frame: its scene.yaml (mesh_to_world) takes them into the room's
        world=lambda wc: [] if wc.split == "train" else PLAN.posenet_world_frame(wc.scene, wc.split, R) or [],
    output:
        frames=posenet_file("frames/{split}_{input}.npy"),
        table=posenet_file("frames/{split}_{input}.tsv"),
    log:
        log_of("encode_posenet", "{scene}/{split}_{input}"),
    benchmark:
        bench_of("encode_posenet", "{scene}/{split}_{input}")
    wildcard_constraints:
        split=f"train|{PN_SET_RE}",
        input="single|triple|normals|jet|rgb",
    conda:
        "../../envs/learning.yaml"
    threads: PN_THREADS
    resources:
        mem_mb=2000,
        runtime=30,
    params:
        size=PN["resize"],
        cap=lambda wc: PN["max_train_frames"] if wc.split == "train" else PN["max_test_frames"],
        code=code("posenet", "encodings", "io"),
    script:
        "../scripts/encode_posenet.py"


rule train_posenet:
    input:
        frames=posenet_file("frames/train_{input}.npy"),
        table=posenet_file("frames/train_{input}.tsv"),
        weights=rule_paths(PLAN.posenet_weights()),
    output:
        model=posenet_file("{input}/model.pt"),
        log=posenet_file("{input}/train_log.csv"),
        timing=posenet_file("{input}/train_timing.json"),
    log:
        log_of("train_posenet", "{scene}/{input}"),
    benchmark:
        bench_of("train_posenet", "{scene}/{input}")
    wildcard_constraints:
        input="single|triple|normals|jet|rgb",
    conda:
        "../../envs/learning.yaml"
    threads: PN_THREADS
    resources:
        mem_mb=6000,
        runtime=30 if PN["crop"] <= 128 else 8 * 60,
        gpu=1,
    params:
        posenet=PLAN.posenet_train_settings(),
        seed=config["seed"],
        device=config["device"],
        allow_pickle=config["posenet"]["allow_pickle"],
        code=code("posenet", "schema", "nets.googlenet", "nets.weights_io", "precision"),
    script:
        "../scripts/train_posenet.py"


rule evaluate_posenet:
    input:
        model=posenet_file("{input}/model.pt"),
        frames=posenet_file("frames/{testset}_{input}.npy"),
        table=posenet_file("frames/{testset}_{input}.tsv"),
        train_timing=posenet_file("{input}/train_timing.json"),
    output:
        predictions=posenet_file("{input}/{testset}/predictions.txt"),
        metrics=posenet_file("{input}/{testset}/metrics.json"),
        timing=posenet_file("{input}/{testset}/timing.json"),
    log:
        log_of("evaluate_posenet", "{scene}/{input}/{testset}"),
    benchmark:
        bench_of("evaluate_posenet", "{scene}/{input}/{testset}")
    wildcard_constraints:
        input="single|triple|normals|jet|rgb",
        testset=PN_SET_RE,
    conda:
        "../../envs/learning.yaml"
    threads: PN_THREADS
    resources:
        mem_mb=3000,
        runtime=15,
    params:
        device=config["device"],
        code=code("posenet", "nets.googlenet", "precision"),
    script:
        "../scripts/evaluate_posenet.py"


rule score_posenet_set:
    input:
        metrics=pn_set_files("metrics.json"),
        predictions=pn_set_files("predictions.txt"),
        timings=pn_set_files("timing.json"),
        train=pn_frames_table("train"),
        test=pn_frames_table(),
    output:
        groundtruth=posenet_file("sets/{testset}/groundtruth.txt"),
        nn=posenet_file("sets/{testset}/baselines/nearest_neighbour.txt"),
        mean=posenet_file("sets/{testset}/baselines/mean_pose.txt"),
        table=posenet_file("sets/{testset}/table.csv"),
        errors=posenet_file("sets/{testset}/errors.tsv"),
        timing=posenet_file("sets/{testset}/timing.csv"),
    log:
        log_of("score_posenet_set", "{scene}/{testset}"),
    benchmark:
        bench_of("score_posenet_set", "{scene}/{testset}")
    wildcard_constraints:
        testset=PN_SET_RE,
    conda:
        "../../envs/learning.yaml"
    threads: PN_THREADS
    resources:
        mem_mb=2000,
        runtime=15,
    params:
        inputs=pn_inputs,
        nn_size=PN["nn_size"],
        seed=config["seed"],
        block_s=PN["block_s"],
        n_bootstrap=PN["n_bootstrap"],
        ci=PN["ci"],
        code=code("posenet", "blockboot"),
    script:
        "../scripts/score_posenet_set.py"


rule summarise_posenet:
    input:
        tables=lambda wc: [posenet_file(f"sets/{s}/table.csv", wc.scene) for s in pn_room_sets(wc)],
        timings=lambda wc: [posenet_file(f"sets/{s}/timing.csv", wc.scene) for s in pn_room_sets(wc)],
        errors=lambda wc: [posenet_file(f"sets/{s}/errors.tsv", wc.scene) for s in pn_room_sets(wc)],
        groundtruths=lambda wc: [posenet_file(f"sets/{s}/groundtruth.txt", wc.scene) for s in pn_room_sets(wc)],
        nn=lambda wc: [posenet_file(f"sets/{s}/baselines/nearest_neighbour.txt", wc.scene) for s in pn_room_sets(wc)],
        predictions=lambda wc: [
            posenet_file(f"{i}/{s}/predictions.txt", wc.scene) for s in pn_room_sets(wc) for i in pn_inputs(wc)
        ],
        train=pn_frames_table("train"),
    output:
        table=report(
            posenet_file("table2.csv"), caption="../report/table2.rst", category="PoseNet", subcategory="{scene}"
        ),
        timing=report(
            posenet_file("timing.csv"),
            caption="../report/posenet_timing.rst",
            category="PoseNet",
            subcategory="{scene}",
        ),
        cdf=report(
            posenet_file("cdf.png"), caption="../report/posenet_cdf.rst", category="PoseNet", subcategory="{scene}"
        ),
        fig5=report(posenet_file("fig5.png"), caption="../report/fig5.rst", category="PoseNet", subcategory="{scene}"),
    log:
        log_of("summarise_posenet", "{scene}"),
    benchmark:
        bench_of("summarise_posenet", "{scene}")
    conda:
        "../../envs/learning.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=15,
    params:
        inputs=pn_inputs,
        test_sets=pn_room_sets,
        code=code("posenet"),
    script:
        "../scripts/summarise_posenet.py"


TARGETS["posenet"] = (
    [posenet_file(f, room) for room in POSENET_ROOMS for f in ("table2.csv", "cdf.png", "fig5.png")]
    + [
        posenet_file(f"sets/{s}/{f}", room)
        for room, r in POSENET_ROOMS.items()
        for s in r["tests"]
        for f in ("groundtruth.txt", "errors.tsv")
    ]
    + [posenet_file(f"{i}/model.pt", room) for room in POSENET_ROOMS for i in PLAN.posenet_room_inputs(room)]
    + [
        posenet_file(f"{i}/{s}/{f}", room)
        for room, r in POSENET_ROOMS.items()
        for i in PLAN.posenet_room_inputs(room)
        for s in r["tests"]
        for f in ("predictions.txt", "metrics.json")
    ]
)


rule posenet:
    input:
        stage_targets("posenet"),
