from synthloc import siamese
from synthloc.smk import run


def main(smk):
    frames = dict(zip(smk.params.ids, smk.input.frames))
    siamese.train(
        smk.wildcards.net,
        dict(smk.params.siamese),
        smk.input.train,
        smk.input.val,
        frames,
        smk.output.model,
        smk.output.log,
        smk.output.png,
        smk.params.ckpt,
        seed=int(smk.params.seed),
        device=smk.params.device,
        config_for_meta={"seed": smk.params.seed, "device": smk.params.device},
        timing_json=smk.output.timing,
        init_path=smk.output.get("init"),  # None: init.pt beside model.pt
    )


run(snakemake, main)
