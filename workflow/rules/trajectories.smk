# trajectories stage (paper 3.1): per trajectory two closed Bezier curves (camera, look-at) around the room, or a
# user's TUM file: results/trajectories/{scene}/{traj}/groundtruth.txt (kept poses), trajectory_full.txt.

from synthloc.utils import stable_seed

TRAJECTORY_FILES = ("groundtruth.txt", "trajectory_full.txt")


rule plan_trajectory:
    input:
        scene=scene_file("scene.yaml"),
        free=scene_file("free_space.png"),
        # a user's TUM pose file used instead of planning (resolved against the project root)
        poses=lambda wc: rule_paths(PLAN.user_poses().get(f"{wc.scene}/{wc.traj}", [])),
    output:
        groundtruth=trajectory_file("groundtruth.txt"),
        full=trajectory_file("trajectory_full.txt"),
    log:
        log_of("plan_trajectory", "{scene}/{traj}"),
    benchmark:
        bench_of("plan_trajectory", "{scene}/{traj}")
    wildcard_constraints:
        # the configured trajectories t00, t01, ... (PoseNet's extrapolation poses have a rule of their own)
        traj="t[0-9]+",
    conda:
        "../../envs/geometry.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        settings={k: v for k, v in config["trajectory"].items() if k not in ("files", "per_scene")},
        seed=lambda wc: stable_seed(config["seed"], "trajectory", wc.scene, wc.traj),
        # PoseNet trajectories keep their camera inside posenet.volume; the others get None
        volume=lambda wc: PLAN.trajectory_volume(wc.scene, wc.traj),
        code=code(
            "trajectories",
            "schema",
            "scenes.__init__",
            "scenes.free_space",
            "scenes.scene_file",
            "scenes.rounding",
            "io.poses",
            "geometry",
        ),
    script:
        "../scripts/plan_trajectory.py"


TARGETS["trajectories"] = [trajectory_file(f, s, t) for s, t in PLAN.trajectories for f in TRAJECTORY_FILES]


rule trajectories:
    input:
        stage_targets("trajectories"),
