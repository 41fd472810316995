from pathlib import Path

from synthloc import report
from synthloc.smk import run


def main(smk):
    i, p = smk.input, smk.params

    def one(name):
        return i[name] if name in i.keys() else None

    inp = report.Inputs(
        fscores=one("fscores"),
        fig2=one("fig2"),
        pr_png=one("pr_png"),
        differences=one("differences"),
        eval_summary=one("eval_summary"),
        revisit_gap=one("revisit_gap"),
        fig2_all=one("fig2_all"),
        gap_png=one("gap_png"),
        overlap_accuracy=one("overlap_accuracy"),
        coefficients=one("coefficients"),
        comparison=one("comparison"),
        models=one("models"),
        shards_summary=one("shards_summary"),
        overlap_hist=one("overlap_hist"),
        overlap_keys=list(p.overlap_keys),
        overlap_roles=list(p.overlap_roles),
        overlap_npy=list(i.overlap_npy),
        overlap_png=list(i.overlap_png),
        nets=list(p.nets),
        train_logs=list(i.train_logs),
        loss_pngs=list(i.loss_pngs),
        siamese_timings=list(i.siamese_timings),
        siamese_validation=list(i.siamese_validation),
        import_keys=list(p.import_keys),
        imports=[f"{d}/import.yaml" for d in i.imports],
        meta=list(i.meta),
        posenet_rooms=list(p.posenet_rooms),
        posenet_tables=list(i.posenet_tables),
        posenet_cdfs=list(i.posenet_cdfs),
        posenet_fig5s=list(i.posenet_fig5s),
        posenet_timings=list(i.posenet_timings),
        other_roles=dict(p.other_roles),
        per_sequence=list(i.per_sequence),
        scans=list(p.scans),
        scan_runs=list(i.scan_runs),
        scan_tops=list(i.scan_tops),
        scan_cdfs=list(i.scan_cdfs),
    )
    report.write_report(
        inp,
        dict(p.config),
        smk.output.report,
        smk.output.manifest,
        results_dir=str(Path(smk.output.report).parent),
        digest=p.digest,
        root=p.root,
        bench_dir=p.bench_dir,
    )


run(snakemake, main)
