from synthloc import render
from synthloc.smk import run


def main(smk):
    render.render_sequence(
        smk.input.mesh,
        smk.input.poses,
        smk.output[0],
        scene_yaml=smk.input.scene,
        lighting=smk.wildcards.lighting,
        camera=dict(smk.params.camera),
        config=dict(smk.params.render),
        seed=int(smk.params.seed),
        scene=smk.wildcards.scene,
        traj=smk.wildcards.traj,
        threads=smk.threads,
        checks=dict(smk.params.checks),
        mesh_scale=float(smk.params.mesh_scale),
    )


run(snakemake, main)
