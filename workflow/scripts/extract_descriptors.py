from synthloc import descriptors
from synthloc.smk import run


def main(smk):
    inp = smk.input
    places = inp.places if "places" in inp.keys() else None
    descriptors.extract(
        f"{smk.wildcards.dataset}/{smk.wildcards.sequence}",
        inp.seq,
        inp.hha,
        inp.depth_model,
        {m: smk.output[m] for m in descriptors.ALL_METHODS if m in smk.output.keys()},
        smk.output.frames,
        smk.output.meta,
        layer=smk.params.layer,
        l2=bool(smk.params.l2),
        batch_size=int(smk.params.batch_size),
        device=smk.params.device,
        intensity_weights=places,
        rgb_frames=None if places else inp.rgb,
        rgb_model=None if places else inp.rgb_model,
        intensity_layout=smk.params.layout,
        intensity_mean=inp.places_mean if "places_mean" in inp.keys() else None,
        intensity_allow_pickle=bool(smk.params.allow_pickle),
        untrained_model=inp.get("untrained_model"),
        bow_vocabulary=inp.get("bow_vocabulary"),
        hha_thumbnail_size=smk.params.get("hha_thumbnail_size", descriptors.HHA_THUMB_SIZE),
        imagenet_weights=inp.get("imagenet_weights"),
    )


run(snakemake, main)
