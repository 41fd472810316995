"""Joint-model fits per second: the vectorised MM fit beside R's lmrob and the per-sample implementation it replaced.

References:
- R 4.2 / robustbase 0.95 `lmrob(O ~ D + I + D:I)` with its defaults took 0.13-0.21 s a fit on 2,000-pair
  bootstrap samples of the default calibration pairs (measured on this kind of machine; quoted, not re-run here:
  R is not a dependency);
- `robust_reference.reference_fit_mm` (statsmodels' deterministic starts and RLM M-step, one sample at a time:
  the implementation before the vectorisation), timed with `--reference` on a few samples.

Samples: B balanced bootstrap draws (seeded) of the committed 2,000-pair sample of the default calibration pairs
(tests/data/joint_calibration_sample.csv), or with `--results DIR` the block-bootstrap samples of a finished
run's calibration sequence, as the workflow draws them. Prints CPU seconds a fit and fits per second for each
model. `--stage DIR` instead runs the joint stage of a finished default run (results/ of `snakemake all`) job by
job, each in a fresh Python process as Snakemake runs them (imports included), and prints the job times and
their sum beside the 259 s the stage took before (fit_joint_model 137 s + fit_joint_per_sequence 119 s +
summarise_joint 3 s).

Usage: .venv/bin/python bench/bench_joint.py [--samples 100] [--reference 5] [--results DIR] [--stage DIR]
To time the code before on the same machine: PYTHONPATH=<a checkout of it>/src ... --stage DIR --before
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from synthloc import joint
from synthloc.contracts import descriptors as descriptor_files
from synthloc.contracts import joint_models, revisit_gap
from synthloc.contracts import overlap as overlap_file
from synthloc.joint import robust
from synthloc.schema import complete

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "tests" / "data" / "joint_calibration_sample.csv"
LMROB_S = (0.13, 0.21)
STAGE_BEFORE_S = {"fit_joint_model": 137.0, "fit_joint_per_sequence": 119.0, "summarise_joint": 3.0}
DEFAULT = {"calibration": "living_04/t00", "n_bootstrap": 100, "per_sequence": 10, "pairs": 2000, "seed": 2016}


def committed_pairs() -> pd.DataFrame:
    d = pd.read_csv(SAMPLE, comment="#")
    return d.loc[d.index.repeat(d["count"])].reset_index(drop=True)


def run_pairs(results: Path, seq: str) -> tuple[pd.DataFrame, joint.FrameBlocks]:
    """A finished run's calibration pairs and frame blocks (the block length of its revisit gap)."""
    desc, ov = results / descriptor_files.folder(seq), results / "overlap" / seq
    pairs = joint.calibration_pairs([desc / "depth.npy"], [desc / "intensity.npy"], [ov / overlap_file.NAME], [seq])
    block_s = joint.block_seconds(revisit_gap.under(results), None)
    return pairs, joint.frame_blocks(pairs, [desc / descriptor_files.FRAMES], block_s)


def fits_per_second(args) -> None:
    if args.results:
        pairs, fb = run_pairs(args.results, args.calibration)
        source = f"{args.results} {args.calibration}"
    else:
        pairs, fb = committed_pairs(), None
        source = str(SAMPLE.relative_to(ROOT))
    idx = joint.bootstrap_indices(pairs["O"].to_numpy(), args.samples, DEFAULT["pairs"], 0.3, DEFAULT["seed"], fb)
    print(
        f"{args.samples} samples of {DEFAULT['pairs']} pairs from {source}; R lmrob {LMROB_S[0]}-{LMROB_S[1]} s a fit"
    )
    print(
        f"{'model':12s} {'MM s/fit':>9s} {'fits/s':>7s} {'x lmrob':>11s}"
        + ("  reference s/fit" if args.reference else "")
    )
    for text in joint.PAPER_MODELS:
        f = joint.parse_formula(text)
        X_all = f.design(pairs["D"].to_numpy(), pairs["I"].to_numpy())
        X, y = X_all[idx], pairs["O"].to_numpy()[idx]
        robust.fit_mm_batch(y[:2], X[:2])  # warm-up
        c0 = time.process_time()
        robust.fit_mm_batch(y, X)
        per = (time.process_time() - c0) / len(y)
        line = f"{text:12s} {per:9.4f} {1 / per:7.1f} {LMROB_S[0] / per:5.1f}-{LMROB_S[1] / per:4.1f}"
        if args.reference:
            from synthloc.joint.robust_reference import reference_fit_mm

            c0 = time.process_time()
            for b in range(args.reference):
                try:
                    reference_fit_mm(y[b], X[b])
                except (np.linalg.LinAlgError, ValueError, ZeroDivisionError):
                    pass
            line += f"  {(time.process_time() - c0) / args.reference:15.4f}"
        print(line, flush=True)


JOB = """
import sys, json
from synthloc import joint
try:  # the joint/ package; before it, top-level modules; before those, everything in joint
    from synthloc.joint import per_sequence as transfer, summary as joint_summary
except ImportError:
    try:
        from synthloc import joint_summary, transfer
    except ImportError:
        transfer = joint_summary = None
kind, a = sys.argv[1], json.loads(sys.argv[2])
job = getattr(transfer, kind, None) or getattr(joint_summary, kind, None) or getattr(joint, kind)
job(*a["args"], **a["kw"])
"""


def stage(args) -> None:
    """The joint stage of a finished run, job by job in fresh processes; prints each job's wall time."""
    import json
    import tempfile

    R = args.stage
    out = Path(tempfile.mkdtemp(prefix="bench_joint_"))
    cal = DEFAULT["calibration"]
    seqs = sorted(str(p.relative_to(R / "descriptors")) for p in (R / "descriptors").glob("*/*") if p.is_dir())
    seqs = [s for s in seqs if (R / "overlap" / s / overlap_file.NAME).exists()]
    gap = joint.block_seconds(revisit_gap.under(R), None)
    J, E = complete({}, "joint"), complete({}, "eval")  # the schema's settings, as the workflow's jobs get them
    mm = {"efficiency": J["efficiency"], "breakdown_point": J["breakdown_point"]}
    common = {
        "bootstrap_pairs": DEFAULT["pairs"],
        "positive_overlap": E["positive_overlap"],
        "seed": DEFAULT["seed"],
        "block_s": gap,
        **mm,
    }

    def files(s, name):
        return str(R / ("overlap" if name == overlap_file.NAME else "descriptors") / s / name)

    jobs = []
    for m in joint.model_set(joint.PAPER_MODELS, []).values():
        kw = {**common, "n_bootstrap": DEFAULT["n_bootstrap"], "frames": [files(cal, descriptor_files.FRAMES)]}
        a = [m.text, [files(cal, "depth.npy")], [files(cal, "intensity.npy")], [files(cal, overlap_file.NAME)], [cal]]
        jobs.append(("fit_joint_model", "fit_model_job", {"args": [*a, str(out / f"{m.slug}.csv")], "kw": kw}))
    fit_csvs = [str(out / f"{m.slug}.csv") for m in joint.model_set(joint.PAPER_MODELS, []).values()]
    kw = {
        "eval_models": ["D + I + D:I", "I + D:I"],
        "alpha": J["alpha"],
        "ci": J["ci"],
        **mm,
        "n_bootstrap": DEFAULT["n_bootstrap"],
        "bootstrap_pairs": DEFAULT["pairs"],
        "positive_overlap": E["positive_overlap"],
        "seed": DEFAULT["seed"],
        "calibration": [cal],
    }
    names = [str(out / n) for n in ("coefficients.csv", "comparison.csv", Path(joint_models.RELPATH).name)]
    if args.before:  # the code before calibration transfer: no slopes, no calibrated R^2
        jobs.append(("summarise_joint", "summarise_job", {"args": [fit_csvs, *names], "kw": kw}))
    else:
        pair_files = [[files(cal, f)] for f in ("depth.npy", "intensity.npy", overlap_file.NAME)]
        kw.update(pair_files=pair_files, frames=[files(cal, descriptor_files.FRAMES)], block_s=gap)
        kw.update(slopes_csv=str(out / "slopes.csv"))
        kw.update(intensity="intensity")  # joint.intensity (the code before the key takes none)
        jobs.append(("summarise_joint", "summarise_job", {"args": [fit_csvs, *names], "kw": kw}))
    for s in seqs:
        kw = {**common, "n_bootstrap": DEFAULT["per_sequence"], "frames": files(s, descriptor_files.FRAMES)}
        kw["models"] = list(joint.PAPER_MODELS)
        if not args.before:
            kw["coefficients"] = names[0]
        a = [s, "evaluation", files(s, "depth.npy"), files(s, "intensity.npy"), files(s, overlap_file.NAME)]
        a.append(str(out / f"{s.replace('/', '_')}.csv"))
        jobs.append(("fit_joint_per_sequence", "per_sequence_job", {"args": a, "kw": kw}))
    wall: dict[str, float] = {}
    cpu: dict[str, float] = {}
    for rule, fn, a in jobs:
        t0, c0 = time.perf_counter(), _children_cpu()
        subprocess.run([sys.executable, "-c", JOB, fn, json.dumps(a)], check=True, stderr=subprocess.DEVNULL)
        dt, dc = time.perf_counter() - t0, _children_cpu() - c0
        wall[rule], cpu[rule] = wall.get(rule, 0.0) + dt, cpu.get(rule, 0.0) + dc
        what = a["args"][0] if rule != "summarise_joint" else "all"
        print(f"{rule:24s} {what:20s} {dt:6.1f} s wall {dc:6.1f} s CPU", flush=True)
    print(f"outputs in {out}")
    for rule, before in STAGE_BEFORE_S.items():
        w, c = wall.get(rule, 0.0), cpu.get(rule, 0.0)
        print(f"{rule:24s} {w:6.1f} s wall {c:6.1f} s CPU (default run: {before:.0f} s)")
    total, total_cpu, before = sum(wall.values()), sum(cpu.values()), sum(STAGE_BEFORE_S.values())
    print(f"{'joint stage':24s} {total:6.1f} s wall {total_cpu:6.1f} s CPU (default run: {before:.0f} s)")


def _children_cpu() -> float:
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--reference", type=int, default=0, help="also time the per-sample reference on this many")
    ap.add_argument("--results", type=Path, help="a finished run's results/ for the calibration pairs")
    ap.add_argument("--calibration", default=DEFAULT["calibration"])
    ap.add_argument("--stage", type=Path, help="run the joint stage of this finished run's results/, job by job")
    ap.add_argument("--before", action="store_true", help="--stage with the jobs' arguments of the code before")
    args = ap.parse_args()
    stage(args) if args.stage else fits_per_second(args)


if __name__ == "__main__":
    main()
