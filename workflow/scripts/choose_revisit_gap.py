from synthloc import revisit_gap
from synthloc.smk import run


def main(smk):
    p = smk.params
    revisit_gap.main(
        list(p.sequences),
        list(smk.input.overlap),
        list(smk.input.seqs),
        float(p.positive_overlap),
        None if p.fixed is None else float(p.fixed),
        smk.output.gap,
    )


run(snakemake, main)
