from synthloc.contracts import revisit_gap
from synthloc.smk import run
from synthloc.study_val import write_validation


def main(smk):
    # the evaluation's block length defaults to the revisit gap; without a gap file (no stage reads one),
    # eval.revisit_gap_s, else 0 (one-frame blocks), stands in for it
    gap_s = revisit_gap.gap_s(smk.input.gap) if smk.input.get("gap") else float(smk.params.eval["revisit_gap_s"] or 0)
    write_validation(
        smk.input.val,
        dict(zip(smk.params.ids, smk.input.frames)),
        smk.input.model,
        smk.input.init,
        smk.output.csv,
        dict(smk.params.eval),
        gap_s,
        int(smk.params.seed),
    )


run(snakemake, main)
