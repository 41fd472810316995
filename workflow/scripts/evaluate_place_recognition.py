from synthloc import evaluate
from synthloc.smk import run


def main(smk):
    p = smk.params
    evaluate.run_job(
        list(p.sequences),
        list(p.roles),
        list(p.kinds),
        {m: list(smk.input[m]) for m in p.methods},
        list(smk.input.overlap),
        list(smk.input.frames),
        list(smk.input.meta),
        list(smk.input.seqs),
        smk.input.models if "models" in smk.input.keys() else None,
        smk.input.gap,
        dict(p.eval),
        int(p.seed),
        {k: smk.output[k] for k in smk.output.keys()},
    )


run(snakemake, main)
