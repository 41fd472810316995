from synthloc import posenet
from synthloc.smk import run


def main(smk):
    posenet.encode(
        list(smk.input.seqs),
        smk.wildcards.input,
        smk.params.size,
        smk.params.cap,
        smk.output.frames,
        smk.output.table,
        threads=smk.threads,
    )


run(snakemake, main)
