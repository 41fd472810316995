from synthloc import encode_frames
from synthloc.smk import run


def main(smk):
    encode_frames.encode_frames(
        smk.input.seq,
        smk.output.frames,
        smk.wildcards.modality,
        int(smk.params.size),
        threads=smk.threads,
        info_path=smk.output.info,
    )


run(snakemake, main)
