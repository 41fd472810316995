# fusion stage: scenes fused from real RGB-D frames (config `fusion:`; TSDF + marching cubes, z up by the dataset's
# gravity, floor at z = 0). Per fused scene: results/scenes/{scene}/mesh.ply, scene.yaml (listing the fused and the
# held-out frames), free_space.png, like every scene, so trajectories and renders use it as they use any scene;
# results/fusion/{scene}/observed.npy (voxel states: 0 unobserved, 1 observed free, 2 behind a surface) and
# results/fusion/{scene}/test/, the held-out frames as a TUM folder with poses in the scene's z-up frame.

FUSION_FILES = ("observed.npy", "test")


# the scene files of a fused scene come from this rule, never from make_scene (whose pattern matches them too)
ruleorder: fuse_scene > make_scene


rule fuse_scene:
    input:
        source=lambda wc: rule_path(PLAN.fusion_source(wc.scene)),
    output:
        mesh=scene_file("mesh.ply"),
        yaml=scene_file("scene.yaml"),
        free=scene_file("free_space.png"),
        observed=fusion_file("observed.npy"),
        test=directory(fusion_file("test")),
    log:
        log_of("fuse_scene", "{scene}"),
    benchmark:
        bench_of("fuse_scene", "{scene}")
    wildcard_constraints:
        scene=PLAN.fused_pattern(),
    conda:
        "../../envs/geometry.yaml"
    threads: 1
    resources:
        mem_mb=2500,
        runtime=10,
    params:
        entry=lambda wc: PLAN.fusion(wc.scene),
        seed=lambda wc: PLAN.scene(wc.scene)["seed"],
        z_range=config["scene_gen"]["obstacle_heights"],
        checks=config["checks"],
        # the source's file list, sizes and mtimes: a frame changed in place fuses the scene again
        source_files=lambda wc: source_files(
            PLAN.fusion_source(wc.scene), PLAN.fusion(wc.scene)["format"], f"fusion entry {wc.scene}"
        ),
        code=code(
            "fusion",
            "schema",
            "io.datasets",
            "io.reader_common",
            "io.sevenscenes",
            "io.icl",
            "io.sun3d",
            "io.tum_rgbd",
            "io.tum_folder",
            "io.sequence",
            "io.images",
            "io.poses",
            "io.mesh",
            "io.checks",
            "geometry",
            "scenes.free_space",
            "scenes.scene_file",
            "scenes.rounding",
        ),
    script:
        "../scripts/fuse_scene.py"


TARGETS["fusion"] = [fusion_file(f, s) for s in PLAN.fused_scenes() for f in FUSION_FILES]


rule fusion:
    input:
        stage_targets("fusion"),
