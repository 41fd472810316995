"""`synthloc evaluate`: place recognition of descriptor or score files against ground-truth overlap."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..contracts import revisit_gap
from ..utils import SynthlocError
from .options import add_block, add_common, read_block

KINDS = ("procedural synthetic", "benchmark synthetic (simulated sensor noise)", "real sensor")
OUT_FILES = {  # run_job's outputs -> file names, as the evaluate_place_recognition rule names them
    "fscores": "fscores.csv",
    "differences": "differences.csv",
    "summary": "summary.csv",
    "gap_curve": "gap_curve.csv",
    "pr": "pr_curves.csv",
    "pr_png": "pr_curves.png",
    "fig2": "fig2.png",
    "fig2_all": "fig2_all_pairs.png",
    "gap_png": "gap_curve.png",
}

HELP = """\
Place recognition (Sizikova et al. 2016, sec. 4, plus the revisit protocol) of one or more sequences, as the
evaluate_place_recognition rule computes it: per sequence, protocol (revisit, all_pairs) and method the best F1,
average precision, ROC-AUC and Recall@N with moving-block bootstrap intervals, paired differences against Time.

input, given once per sequence and in the same order (sequence k takes the k-th of each):
  --overlap FILE        the ground truth, N x N (overlap.npy of `synthloc overlap`); positives O >= --positive-overlap
  --descriptors DIR     a descriptors folder (`synthloc descriptors`): its <method>.npy, frames.csv, meta.yaml
  --descriptor NAME=F   a descriptor of your own, N x F .npy (scored by minus the Euclidean distance)
  --score NAME=F        a score matrix of your own, N x N .npy, higher = more alike (pair i < j reads S[i, j])
  --frames FILE         frames.csv with the frames' timestamps (default: DIR/frames.csv, else --seq's)
  --seq DIR             the TUM folder (timestamps; camera positions for the gap in metres)
  --key, --role         the sequence's name (dataset/sequence; default the overlap's folder's last two parts)
                        and role (evaluation, or calibration: the F1-at-calibration-threshold columns);
  --kind                what it is (for the summary); --role and --kind given once apply to every sequence.
  The revisit gap: --gap-json (the workflow's choose_revisit_gap file) or --revisit-gap-s SECONDS.
  --models FILE         joint models (joint/models.json): also the Joint-OLS / Joint-MM methods (need Depth and
                        the intensity descriptor models.json names: Intensity, or Intensity-ImageNet).
output: OUT/fscores.csv, differences.csv, summary.csv, gap_curve.csv, pr_curves.csv (tables) and fig2.png,
        fig2_all_pairs.png, pr_curves.png, gap_curve.png (figures), as under results/eval/.
"""


def register(sub) -> None:
    """Add the evaluate subcommand."""
    p = sub.add_parser(
        "evaluate",
        help="overlap + descriptors or scores -> F1/AP/Recall tables and figures",
        description=HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("out", metavar="OUT", help="the folder to write the tables and figures to")
    g = p.add_argument_group("per sequence (repeat once per sequence, in the same order)")
    g.add_argument("--overlap", action="append", required=True, metavar="FILE", help="overlap.npy (N x N)")
    g.add_argument("--descriptors", action="append", metavar="DIR", help="a descriptors folder")
    g.add_argument("--descriptor", action="append", metavar="NAME=FILE", help="an N x F descriptor .npy")
    g.add_argument("--score", action="append", metavar="NAME=FILE", help="an N x N similarity .npy")
    g.add_argument("--frames", action="append", metavar="FILE", help="frames.csv (timestamps)")
    g.add_argument("--seq", action="append", metavar="DIR", help="the TUM folder")
    g.add_argument("--key", action="append", help="dataset/sequence")
    g.add_argument("--role", action="append", choices=("evaluation", "calibration"), help="default: evaluation")
    g.add_argument("--kind", action="append", choices=KINDS, help="default: real sensor")
    g = p.add_argument_group("all sequences")
    g.add_argument(
        "--gap-json", metavar="FILE", help=f"the revisit gap from choose_revisit_gap ({revisit_gap.RELPATH})"
    )
    g.add_argument("--models", metavar="FILE", help="joint/models.json: also evaluate the joint models")
    add_block(p, "eval")
    add_common(p, seed=True)
    p.set_defaults(run=run_evaluate)


def _per_sequence(values: list | None, n: int, flag: str, default=None, broadcast: bool = False) -> list:
    """One value per sequence: as given (n values), one value for all (`broadcast`), or the default."""
    if not values:
        return [default] * n
    if broadcast and len(values) == 1:
        return values * n
    if len(values) != n:
        raise SynthlocError(
            f"{flag} given {len(values)} times for {n} sequences (--overlap): give it once per sequence"
        )
    return list(values)


def _named(values: list | None, n: int, flag: str) -> dict[str, list[str]]:
    """NAME=FILE options grouped by name, each name once per sequence."""
    out: dict[str, list[str]] = {}
    for v in values or []:
        name, sep, path = v.partition("=")
        if not sep or not name or not path:
            raise SynthlocError(f"{flag} {v!r}: expected NAME=FILE")
        out.setdefault(name, []).append(path)
    for name, files in out.items():
        if len(files) != n:
            raise SynthlocError(f"{flag} {name}= given {len(files)} times for {n} sequences: once per sequence")
    return out


def _check_files(paths, what: str) -> None:
    """A clear error for the first given path that does not exist (before any file is read)."""
    for p in paths:
        if p and not Path(p).exists():
            raise SynthlocError(f"{what} {p}: not found")


def run_evaluate(args) -> None:
    """`synthloc evaluate`: pair the per-sequence options, gather the descriptor files, call `evaluate.run_job`."""
    from ..contracts import descriptors as descriptor_files
    from ..contracts.descriptors import FILES
    from ..evaluate import run_job

    n = len(args.overlap)
    dirs = _per_sequence(args.descriptors, n, "--descriptors")
    seqs = _per_sequence(args.seq, n, "--seq")
    frames = _per_sequence(args.frames, n, "--frames")
    roles = _per_sequence(args.role, n, "--role", "evaluation", broadcast=True)
    kinds = _per_sequence(args.kind, n, "--kind", "real sensor", broadcast=True)
    keys = _per_sequence(args.key, n, "--key")
    keys = [k or "/".join(Path(o).resolve().parent.parts[-2:]) for k, o in zip(keys, args.overlap)]
    for k in keys:
        if k.count("/") != 1 or not all(k.split("/")):
            raise SynthlocError(f"--key {k!r}: expected dataset/sequence")
    if len(set(keys)) != n:
        raise SynthlocError(f"two sequences share a key ({', '.join(keys)}): give --key once per sequence")
    _check_files(args.overlap, "--overlap")
    _check_files(dirs + seqs + frames + [args.gap_json, args.models], "input")
    descriptors = _named(args.descriptor, n, "--descriptor")
    scores = _named(args.score, n, "--score")
    if dirs[0]:
        for method, stem in FILES.items():
            present = [d is not None and (Path(d) / f"{stem}.npy").is_file() for d in dirs]
            if present[0]:
                if not all(present):
                    raise SynthlocError(f"{dirs[present.index(False)]}: no {stem}.npy, which {dirs[0]} has")
                descriptors.setdefault(method, [str(Path(d) / f"{stem}.npy") for d in dirs])
    for k, d in enumerate(dirs):
        if d and frames[k] is None and (Path(d) / descriptor_files.FRAMES).is_file():
            frames[k] = str(Path(d) / descriptor_files.FRAMES)
    meta = [Path(d) / descriptor_files.META if d else None for d in dirs]
    meta = [str(m) if m is not None and m.is_file() else None for m in meta]
    if not descriptors and not scores:
        raise SynthlocError("nothing to evaluate: give --descriptors, --descriptor NAME=FILE or --score NAME=FILE")
    e = read_block(args, "eval")
    gap = args.gap_json or e["revisit_gap_s"]
    if gap is None:
        raise SynthlocError(f"the revisit gap: give --gap-json ({revisit_gap.RELPATH}) or --revisit-gap-s SECONDS")
    out = Path(args.out)
    fs = run_job(
        keys,
        roles,
        kinds,
        descriptors,
        args.overlap,
        frames,
        meta,
        seqs,
        args.models,
        gap,
        e,
        args.seed,
        {k: out / f for k, f in OUT_FILES.items()},
        scores=scores,
    )
    head = fs[(fs["protocol"] == "revisit") & fs["best_f1"].notna()].sort_values("best_f1", ascending=False)
    best = ", ".join(f"{r.key} {r.method} {r.best_f1:.3f}" for r in head.drop_duplicates("key").itertuples())
    best = best or "none (no pair farther apart than the revisit gap)"
    print(f"{out}: {n} sequence(s), {fs['method'].nunique()} methods; best revisit F1: {best}")
