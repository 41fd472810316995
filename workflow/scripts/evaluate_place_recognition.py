from synthloc import evaluate
from synthloc.smk import run


def main(smk):
    p = smk.params
    st = evaluate.EvalSettings(
        positive_overlap=float(p.positive_overlap),
        thresholds=int(p.thresholds),
        exclude_window=int(p.exclude_window),
        n_bootstrap=int(p.n_bootstrap),
        ci=float(p.ci),
        recall_at=tuple(int(k) for k in p.recall_at),
        seed=int(p.seed),
    )
    models = smk.input.models if "models" in smk.input.keys() else None
    evaluate.run_job(
        p.sequences,
        p.roles,
        smk.input.depth,
        smk.input.intensity,
        smk.input.thumbnail,
        smk.input.overlap,
        smk.input.meta,
        models,
        smk.output.fscores,
        smk.output.pr,
        smk.output.pr_png,
        smk.output.fig2,
        st,
    )


run(snakemake, main)
