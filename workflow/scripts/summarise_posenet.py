from pathlib import Path

from synthloc import posenet
from synthloc.smk import run


def main(smk):
    posenet.summarise(
        list(smk.params.inputs),
        list(smk.input.metrics),
        list(smk.input.predictions),
        smk.input.train,
        smk.input.test,
        smk.output.groundtruth,
        smk.output.table,
        smk.output.cdf,
        smk.output.fig5,
        Path(smk.output.nn).parent,
        nn_size=smk.params.nn_size,
        scene=smk.wildcards.scene,
        threads=smk.threads,
        timing_paths=list(smk.input.timings),
        timing_out=smk.output.timing,
    )


run(snakemake, main)
