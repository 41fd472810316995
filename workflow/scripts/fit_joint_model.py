from synthloc import joint
from synthloc.smk import run


def main(smk):
    p = smk.params
    joint.fit_model_job(
        p.formula,
        smk.input.depth,
        smk.input.intensity,
        smk.input.overlap,
        p.sequences,
        smk.output.fits,
        n_bootstrap=int(p.n_bootstrap),
        bootstrap_pairs=int(p.bootstrap_pairs),
        positive_overlap=float(p.positive_overlap),
        seed=int(p.seed),
        efficiency=float(p.efficiency),
        breakdown_point=float(p.breakdown_point),
        frames=list(smk.input.frames),
        block_s=joint.block_seconds(smk.input.gap, p.block_s),
    )


run(snakemake, main)
