from synthloc.scan.run import run_scan
from synthloc.smk import run


def main(smk):
    run_scan(
        smk.input.map, smk.input.query, smk.output.run, dict(smk.params.block), smk.threads, dict(smk.params.checks)
    )


run(snakemake, main)
