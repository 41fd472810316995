"""`synthloc <stage> ...` (also `python -m synthloc`): one stage of the workflow on your own data, without Snakemake.

Each subcommand calls the same package function as the workflow rule's script, with the config block's keys as
options (defaults from the schema), so that the same inputs give the same files:

- `import`: any supported dataset format -> a TUM folder (`synthloc.io.datasets.import_dataset`);
- `overlap`: a TUM folder -> overlap.npy, pairs.parquet, overlap.png (`synthloc.overlap.compute_overlap`);
- `hha`: a TUM folder or a folder of depth PNGs -> HHA PNGs (`synthloc.encodings.hha`; with --size the workflow's
  Siamese frames, `synthloc.encode_frames.encode_sequence`);
- `descriptors`: a TUM folder + trained Siamese models -> descriptors (`synthloc.descriptors.extract`);
- `evaluate`: overlap + descriptor or score files -> F1/AP/Recall tables and figures (`synthloc.evaluate.run_job`);
- `relocalise`: a TUM folder + a trained PoseNet -> TUM (evo-readable) predictions (`synthloc.posenet.evaluate`);
- `scan`: a mapping TUM folder + a query TUM folder -> relocalised depth frames (`synthloc.scan.run.run_scan`);
- `scan-tune`: a mapping TUM folder -> the scan's retrieval and ranking settings compared and chosen on its frames
  alone, leave-block-out (`synthloc.scan.tune.tune`);
- `stage RULE`: any rule of the workflow (`--list`), through the very entry its script runs
  (`synthloc.stage`: `main(conf, inputs, outputs, threads)`), its files and conf named as in the rule.

Errors in the input (a missing file, a value out of range) end the command with one line on stderr and exit
status 1 (a malformed command line: status 2), never a traceback. OUT is checked writable before any work
(`utils.check_writable`), and an OSError while writing (a full disk) is one line naming the file too.
"""

from __future__ import annotations

import argparse
import logging
import sys

from ..utils import SynthlocError, check_writable, set_threads, setup_logging

PROG = "synthloc"


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (`synthloc overlap: error: ...`), exit status 2."""

    def error(self, message: str):
        """Print the argparse error as one line naming the command, and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> Parser:
    """The `synthloc` parser with every stage's subcommand (registered by the geometry, learning, evaluate, scan
    modules)."""
    from . import evaluate, geometry, learning, scan, stage

    ap = Parser(
        prog=PROG,
        description=__doc__.split("\n\n")[0],
        epilog="Run `synthloc <stage> --help` for a stage's inputs, outputs, formats and options.",
    )
    sub = ap.add_subparsers(dest="stage", metavar="<stage>", parser_class=Parser, required=True)
    for module in (geometry, learning, evaluate, scan, stage):
        module.register(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Parse the command line, run the stage, and turn a `SynthlocError` into one line and exit status 1."""
    ap = build_parser()
    args = ap.parse_args(argv)
    setup_logging(None, logging.WARNING if getattr(args, "quiet", False) else logging.INFO)
    if getattr(args, "threads", 1) < 1:
        ap.exit(2, f"{PROG} {args.stage}: error: --threads must be >= 1, got {args.threads}\n")
    set_threads(getattr(args, "threads", 1))
    try:
        if args.out is not None:  # `stage` checks each of its outputs' folders itself
            check_writable(args.out, replaced=args.stage == "import")  # before any work (import replaces OUT)
        args.run(args)
    except SynthlocError as e:
        print(f"{PROG} {args.stage}: error: {e}", file=sys.stderr)
        return 1
    except OSError as e:  # the disk filled up or a file vanished while writing: the file and why, no traceback
        where = f"{e.filename}: " if e.filename else ""
        print(f"{PROG} {args.stage}: error: {where}{e.strerror or e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG} {args.stage}: interrupted", file=sys.stderr)
        return 130
    return 0
