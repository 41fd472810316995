from synthloc import shards
from synthloc.contracts import revisit_gap
from synthloc.pair_sampling import Sampling
from synthloc.smk import run


def main(smk):
    p = smk.params
    overlaps = {"train": dict(zip(p.train_ids, smk.input.train)), "val": dict(zip(p.val_ids, smk.input.val))}
    cameras = {"train": dict(zip(p.train_ids, smk.input.train_seqs)), "val": dict(zip(p.val_ids, smk.input.val_seqs))}
    gap = revisit_gap.gap_s(smk.input.gap[0]) if smk.input.gap else None
    sampling = Sampling.from_blocks(dict(p.shards), p.threshold, p.eval_positive, gap)
    shards.build_shards(
        overlaps,
        {"train": smk.output.train, "val": smk.output.val},
        smk.output.summary,
        smk.output.hist,
        seed=int(p.seed),
        pairs_per_shard=int(p.shards["pairs_per_shard"]),
        sampling=sampling,
        cameras=cameras,
    )


run(snakemake, main)
