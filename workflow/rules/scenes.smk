# scenes stage: one room per config scene, procedural (bathroom / living_room / office) or a user mesh:
# results/scenes/{scene}/mesh.ply (metres, z up, face colours), scene.yaml, free_space.png (planning grid).

SCENE_FILES = ("mesh.ply", "scene.yaml", "free_space.png")


rule make_scene:
    input:
        # user-mesh scenes depend on their mesh file (resolved against the project root); procedural ones on nothing
        unpack(lambda wc: {"mesh": rule_path(PLAN.scene_meshes()[wc.scene])} if wc.scene in PLAN.scene_meshes() else {}),
    output:
        mesh=scene_file("mesh.ply"),
        yaml=scene_file("scene.yaml"),
        free=report(
            scene_file("free_space.png"),
            caption="../report/free_space.rst",
            category="Scenes",
            subcategory="{scene}",
        ),
    log:
        log_of("make_scene", "{scene}"),
    benchmark:
        bench_of("make_scene", "{scene}")
    conda:
        "../../envs/geometry.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        # the scene's config entry with its seed filled in; its trajectory count does not change the scene
        spec=lambda wc: {k: v for k, v in PLAN.scene(wc.scene).items() if k != "trajectories"},
        scene_gen=config["scene_gen"],
        # a user mesh's size is checked before its free space is sampled
        checks=config["checks"],
        code=code("scenes", "schema", "io.mesh", "io.checks"),
    script:
        "../scripts/make_scene.py"


TARGETS["scenes"] = [scene_file(f, s) for s in PLAN.scenes for f in SCENE_FILES]


rule scenes:
    input:
        stage_targets("scenes"),
