"""The revisit gap stage (rule `choose_revisit_gap`): after overlap, before shards, the joint model and the
evaluation, which all read its file through `contracts.revisit_gap`.

The gap is chosen on calibration and validation sequences only (`protocols.choose_gap`: per sequence the first
lag whose positive rate falls below the sequence's overall rate, then the median), or fixed by the config.
"""

from __future__ import annotations

import pandas as pd

from .contracts import overlap as overlap_file
from .contracts import revisit_gap
from .io.tum_folder import read_sequence
from .protocols import check_timestamps, choose_gap
from .protocols import revisit_gap as gap_of
from .utils import SynthlocError


def main(conf, inputs, outputs, threads: int = 1) -> dict:
    """Rule choose_revisit_gap: the gap from the calibration and validation sequences (`sequences`; their
    `overlap` matrices and TUM folders `seqs`), or `fixed` (eval.revisit_gap_s), into `gap`."""
    fixed = conf["fixed"]
    return choose(
        list(conf["sequences"]),
        list(inputs.overlap),
        list(inputs.seqs),
        float(conf["positive_overlap"]),
        None if fixed is None else float(fixed),
        outputs.gap,
    )


def choose(
    keys: list[str], overlaps: list[str], seq_dirs: list[str], positive: float, fixed: float | None, out_json
) -> dict:
    """Write the revisit gap file (`contracts.revisit_gap`) with the gap, how it was chosen and on which
    sequences; return what it holds.

    keys/overlaps/seq_dirs: the calibration and validation sequences (never evaluation ones). `fixed` is the
    config's eval.revisit_gap_s (None: chosen from these sequences).
    """
    data = {}
    for key, o, d in zip(keys, overlaps, seq_dirs):
        seq = read_sequence(d)
        O = overlap_file.read_pairs(o)
        if len(seq) != O.shape[0]:
            raise SynthlocError(f"{o}: {O.shape[0]} frames but {d} has {len(seq)}")
        data[key] = (O, check_timestamps(seq.timestamps, d))
    if fixed is not None:
        gap, source = float(fixed), "config eval.revisit_gap_s"
        table = pd.DataFrame([{"sequence": k, **gap_of(*v, positive)} for k, v in data.items()])
    else:
        gap, table = choose_gap(data, positive)
        source = "median over the calibration and validation sequences of the first lag below the overall positive rate"
    return revisit_gap.write(
        out_json, revisit_gap.RevisitGap(gap, source, positive, table.to_dict("records") if len(table) else [])
    )
