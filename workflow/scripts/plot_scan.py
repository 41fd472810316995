from synthloc.scan.figures import plot_from_folders
from synthloc.smk import run


def main(smk):
    plot_from_folders(smk.input.run, smk.input.map, smk.output.top, smk.output.cdf, smk.wildcards.scan)


run(snakemake, main)
