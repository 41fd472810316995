from synthloc.fusion import stage
from synthloc.smk import run


def main(smk):
    stage.fuse_scene(
        smk.wildcards.scene,
        dict(smk.params.entry),
        smk.input.source,
        smk.output.mesh,
        smk.output.yaml,
        smk.output.free,
        smk.output.observed,
        smk.output.test,
        z_range=tuple(smk.params.z_range),
        seed=int(smk.params.seed),
        checks=dict(smk.params.checks),
    )


run(snakemake, main)
