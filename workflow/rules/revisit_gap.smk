# revisit gap stage: the time (s) two frames must be apart for a match to count as recognising a revisited place,
# chosen on the calibration and Siamese validation sequences only (never evaluation ones), or fixed by
# eval.revisit_gap_s. It comes after overlap and before shards: the Siamese positives (shards.positive_min_gap_s
# null), the joint model's bootstrap blocks and the evaluation's revisit protocol all read it, through
# synthloc.contracts.revisit_gap.

GAP_SEQS = PLAN.gap_sequences()


rule choose_revisit_gap:
    input:
        overlap=[overlap_file(k=k) for k in GAP_SEQS],
        seqs=[seq_dir(k.dataset, k.sequence) for k in GAP_SEQS],
    output:
        gap=revisit_gap_file(),
    log:
        log_of("choose_revisit_gap", "all"),
    benchmark:
        bench_of("choose_revisit_gap", "all")
    conda:
        "../../envs/stats.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        sequences=[k.id for k in GAP_SEQS],
        positive_overlap=config["eval"]["positive_overlap"],
        fixed=config["eval"]["revisit_gap_s"],
        code=code("revisit_gap", "protocols", "pairs", "io.tum_folder"),
    script:
        "../scripts/choose_revisit_gap.py"


TARGETS["revisit_gap"] = [revisit_gap_file()] if PLAN.needs_revisit_gap() else []


rule revisit_gap:
    input:
        stage_targets("revisit_gap"),
