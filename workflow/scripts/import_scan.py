from synthloc.scan.source import import_half
from synthloc.smk import run


def main(smk):
    import_half(
        dict(smk.params.entry),
        smk.wildcards.half,
        smk.input.source,
        smk.output.folder,
        threads=smk.threads,
        checks=dict(smk.params.checks),
    )


run(snakemake, main)
