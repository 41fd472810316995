from synthloc import posenet
from synthloc.smk import run


def main(smk):
    weights = smk.input.weights[0] if len(smk.input.weights) else None
    posenet.train(
        smk.wildcards.input,
        smk.input.frames,
        smk.input.table,
        smk.output.model,
        smk.output.log,
        dict(smk.params.posenet),
        seed=int(smk.params.seed),
        scene=smk.wildcards.scene,
        device=smk.params.device,
        init_weights=weights,
        threads=smk.threads,
        allow_pickle=bool(smk.params.allow_pickle),
        timing_out=smk.output.timing,
    )


run(snakemake, main)
