"""`eval/revisit_gap.json`: the revisit gap the evaluation, the Siamese pair shards and the joint model's bootstrap
blocks share, chosen on calibration and validation sequences only (the `revisit_gap` stage) or fixed by the config.

Layout: {"gap_s": seconds >= 0, "source": how it was chosen, "positive_overlap": the O threshold of a positive,
"sequences": [{"sequence": key, "gap_s": that sequence's own gap or null, ...}]}.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..utils import SynthlocError, atomic_write

RELPATH = "eval/revisit_gap.json"  # under the results folder; common.smk spells it from here


@dataclass(frozen=True)
class RevisitGap:
    """The gap (s), how it was chosen, the positive threshold it was chosen at, and the per-sequence rows."""

    gap_s: float
    source: str
    positive_overlap: float
    sequences: list[dict] = field(default_factory=list)

    def chosen_on(self) -> list[str]:
        """The sequences whose own gap entered the choice (those that had one)."""
        return [r["sequence"] for r in self.sequences if r.get("gap_s") is not None]


def write(path: str | Path, gap: RevisitGap) -> dict:
    """Write the file atomically (NaNs as null, so that it stays JSON); returns what was written."""
    rows = [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()} for r in gap.sequences]
    out = {"gap_s": float(gap.gap_s), "source": gap.source, "positive_overlap": gap.positive_overlap, "sequences": rows}
    with atomic_write(path, "w") as fh:
        json.dump(out, fh, indent=1)
    return out


def read(path: str | Path) -> RevisitGap:
    """The file's contents, checked: a finite gap >= 0 in seconds and a list of sequences; one line naming the file
    and saying to rerun choose_revisit_gap otherwise."""
    try:
        d = json.loads(Path(path).read_text())
        gap = float(d["gap_s"])
        seqs = d.get("sequences", [])
        if not isinstance(seqs, list):
            raise TypeError("'sequences' is not a list")
        out = RevisitGap(gap, str(d.get("source", "?")), float(d.get("positive_overlap", math.nan)), seqs)
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
        raise SynthlocError(f"{path}: cannot read the revisit gap ({e}); rerun choose_revisit_gap") from None
    if not math.isfinite(gap) or gap < 0:
        raise SynthlocError(f"{path}: the revisit gap must be a finite number of seconds >= 0, found {gap}")
    return out


def gap_s(path: str | Path) -> float:
    """The gap in seconds alone (what the shards, the joint model's blocks and the evaluation need)."""
    return read(path).gap_s


def under(results: str | Path) -> Path:
    """The file of a run whose results folder is `results` (studies and benches read finished runs)."""
    return Path(results) / RELPATH
