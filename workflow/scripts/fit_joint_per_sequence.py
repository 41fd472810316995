from synthloc import joint
from synthloc.joint import per_sequence
from synthloc.smk import run


def main(smk):
    p, i, w = smk.params, smk.input, smk.wildcards
    per_sequence.per_sequence_job(
        f"{w.dataset}/{w.sequence}",
        p.role,
        i.depth,
        i.intensity,
        i.overlap,
        smk.output.table,
        models=list(p.models),
        n_bootstrap=int(p.n_bootstrap),
        bootstrap_pairs=int(p.bootstrap_pairs),
        positive_overlap=float(p.positive_overlap),
        seed=int(p.seed),
        efficiency=float(p.efficiency),
        breakdown_point=float(p.breakdown_point),
        frames=i.frames,
        block_s=joint.block_seconds(i.gap, p.block_s),
        coefficients=i.coefficients[0] if i.coefficients else None,
    )


run(snakemake, main)
