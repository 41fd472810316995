from synthloc import protocols
from synthloc.smk import run


def main(smk):
    p = smk.params
    protocols.gap_job(
        list(p.sequences),
        list(smk.input.overlap),
        list(smk.input.seqs),
        float(p.positive_overlap),
        None if p.fixed is None else float(p.fixed),
        smk.output.gap,
    )


run(snakemake, main)
