from synthloc import shards
from synthloc.smk import run


def main(smk):
    overlaps = {
        "train": dict(zip(smk.params.train_ids, smk.input.train)),
        "val": dict(zip(smk.params.val_ids, smk.input.val)),
    }
    shards.build_shards(
        overlaps,
        {"train": smk.output.train, "val": smk.output.val},
        smk.output.summary,
        smk.output.hist,
        threshold=float(smk.params.threshold),
        seed=int(smk.params.seed),
        pairs_per_shard=int(smk.params.pairs_per_shard),
        max_pairs=smk.params.max_pairs,
    )


run(snakemake, main)
