# render stage: one TUM RGB-D folder per trajectory and lighting (Embree depth, Lambertian room lights),
# results/render/{scene}/{traj}/{lighting}/. Depth never depends on the lighting.


rule render_sequence:
    input:
        mesh=scene_file("mesh.ply"),
        scene=scene_file("scene.yaml"),
        poses=trajectory_file("groundtruth.txt"),
    output:
        folder=directory(render_dir()),
    log:
        log_of("render_sequence", "{scene}/{traj}/{lighting}"),
    benchmark:
        bench_of("render_sequence", "{scene}/{traj}/{lighting}")
    conda:
        "../../envs/geometry.yaml"
    threads: workflow.cores
    resources:
        mem_mb=lambda wc, threads: 1500 + 250 * threads,
        runtime=30,
    params:
        # a fused scene may name its real sensor's camera (fusion entry `camera`); others use the config camera
        camera=lambda wc: PLAN.render_camera(wc.scene),
        # the render config without the list of lightings and the other lighting's levels (adding a lighting or
        # retuning 'dim' does not rerun the 'on' renders), the depth noise switched on by the trajectory's role
        # (siamese.train_noise, eval.depth_noise, posenet.noise; render.noise.enabled for every non-PoseNet render)
        render=lambda wc: PLAN.render_settings(wc.scene, wc.traj, wc.lighting),
        seed=config["seed"],
        checks=config["checks"],
        mesh_scale=lambda wc: PLAN.scene(wc.scene)["scale"],
        code=code(
            "render",
            "irradiance",
            "depth_noise",
            "io.checks",
            "schema",
            "geometry",
            "io.tum_folder",
            "io.images",
            "io.poses",
            "io.mesh",
        ),
    script:
        "../scripts/render_sequence.py"


TARGETS["render"] = [render_dir(s, t, l) for s, t, l in PLAN.renders()]


rule render:
    input:
        stage_targets("render"),
