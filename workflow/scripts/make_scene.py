from synthloc import scenes
from synthloc.smk import run


def main(smk):
    mesh = smk.input.mesh if "mesh" in smk.input.keys() else None
    scenes.make_scene(
        smk.wildcards.scene,
        dict(smk.params.scene),
        dict(smk.params.scene_gen),
        smk.output.mesh,
        smk.output.yaml,
        smk.output.free,
        mesh_path=mesh,
        checks=dict(smk.params.checks),
    )


run(snakemake, main)
