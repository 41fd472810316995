from synthloc.io import datasets
from synthloc.smk import run


def main(smk):
    datasets.import_dataset(
        dict(smk.params.entry), smk.input.source, smk.output[0], threads=smk.threads, checks=dict(smk.params.checks)
    )


run(snakemake, main)
