from synthloc import joint
from synthloc.joint import summary as joint_summary
from synthloc.smk import run


def main(smk):
    p = smk.params
    joint_summary.summarise_job(
        smk.input.fits,
        smk.output.coefficients,
        smk.output.comparison,
        smk.output.models,
        eval_models=list(p.eval_models),
        intensity=str(p.intensity),
        alpha=float(p.alpha),
        ci=float(p.ci),
        efficiency=float(p.efficiency),
        breakdown_point=float(p.breakdown_point),
        n_bootstrap=int(p.n_bootstrap),
        bootstrap_pairs=int(p.bootstrap_pairs),
        positive_overlap=float(p.positive_overlap),
        seed=int(p.seed),
        calibration=list(p.sequences),
        pair_files=(list(smk.input.depth), list(smk.input.intensity), list(smk.input.overlap)),
        frames=list(smk.input.frames),
        block_s=joint.block_seconds(smk.input.gap, p.block_s),
        slopes_csv=smk.output.slopes,
        monotone=str(p.monotone),
        monotone_tolerance=float(p.monotone_tolerance),
    )


run(snakemake, main)
