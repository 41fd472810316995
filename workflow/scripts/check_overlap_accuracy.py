from synthloc import overlap
from synthloc.smk import run


def main(smk):
    p = smk.params
    overlap.accuracy_job(
        smk.input.seq,
        smk.output.table,
        n_frames=int(p.n_frames),
        stride=int(p.stride),
        max_depth=float(p.max_depth),
        eps=float(p.eps),
        voxel_fraction=float(p.voxel_fraction),
        threads=smk.threads,
    )


run(snakemake, main)
