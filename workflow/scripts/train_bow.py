from synthloc import bow
from synthloc.smk import run


def main(smk):
    bow.train_bow_job(
        list(smk.input.seqs),
        smk.output.vocabulary,
        k=int(smk.params.words),
        seed=int(smk.params.seed),
        n_features=int(smk.params.features),
        max_descriptors=int(smk.params.max_descriptors),
    )


run(snakemake, main)
