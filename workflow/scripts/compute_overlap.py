from synthloc import overlap
from synthloc.smk import run


def main(smk):
    overlap.compute_overlap(
        smk.input.seq,
        smk.output.overlap,
        smk.output.pairs,
        smk.output.plot,
        stride=int(smk.params.stride),
        max_depth=float(smk.params.max_depth),
        eps=float(smk.params.eps),
        method=smk.params.method,
        voxel_fraction=float(smk.params.voxel_fraction),
        threads=smk.threads,
        checks=dict(smk.params.checks),
        title=f"{smk.wildcards.dataset}/{smk.wildcards.sequence} ({smk.params.method})",
    )


run(snakemake, main)
