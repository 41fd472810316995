"""What every report section shares: the inputs (`Inputs`), the Markdown being written (`Doc`), and tables.

`Inputs` lists the paths the report reads, `Doc` collects Markdown lines with paths made relative to the
report's folder, `fmt` / `md_table` turn numbers and DataFrames into Markdown, and `read_csv` / `read_yaml` /
`read_json` read a stage's file or give None / {} when it is absent (optional stages, or the timings' side files
of a run from before they existed); `nth` picks a list's entry or None. The section modules build on these.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from ..utils import SynthlocError


# -- small helpers -------------------------------------------------------------------------------------------------
def fmt(x, nd: int = 3) -> str:
    """A number for a table: fixed decimals, '-' for missing."""
    if x is None or x is pd.NA or (isinstance(x, (float, np.floating)) and not np.isfinite(x)):
        return "-"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        return f"{x:.{nd}f}"
    return str(x).replace("|", "\\|").replace("\n", " ")


def md_table(df: pd.DataFrame, nd: int = 3, max_rows: int | None = None) -> list[str]:
    """A GitHub Markdown table of a DataFrame (floats with `nd` decimals)."""
    if df is None or df.empty:
        return ["(empty)"]
    shown = df if max_rows is None else df.head(max_rows)
    lines = [
        "| " + " | ".join(fmt(str(c)) for c in shown.columns) + " |",
        "|" + "|".join("---" for _ in shown.columns) + "|",
    ]
    for row in shown.itertuples(index=False):
        lines.append("| " + " | ".join(fmt(v, nd) for v in row) + " |")
    if max_rows is not None and len(df) > max_rows:
        lines.append(f"\n({len(df) - max_rows} more rows in the CSV)")
    return lines


def read_csv(path) -> pd.DataFrame | None:
    if not path or not Path(path).exists():
        return None
    try:
        return pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as e:
        raise SynthlocError(f"{path}: cannot read table ({e})") from None


def read_json(path) -> dict:
    if not path or not Path(path).exists():
        return {}
    try:
        return json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise SynthlocError(f"{path}: cannot read JSON ({e})") from None


def nth(paths: Sequence[str], k: int) -> str | None:
    """paths[k], or None past the end (an input list the workflow does not pass)."""
    return paths[k] if k < len(paths) else None


def read_yaml(path) -> dict:
    if not path or not Path(path).exists():
        return {}
    try:
        return yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as e:
        raise SynthlocError(f"{path}: cannot read YAML ({e})") from None


@dataclass
class Inputs:
    """Everything the report reads (paths; lists in the order of their `*_keys`)."""

    fscores: str | None = None
    fig2: str | None = None
    pr_png: str | None = None
    differences: str | None = None  # eval/differences.csv: paired differences with block-bootstrap intervals
    eval_summary: str | None = None  # eval/summary.csv: wins per comparison and group of sequences
    revisit_gap: str | None = (
        None  # choose_revisit_gap's file (contracts.revisit_gap): the gap and the sequences that chose it
    )
    fig2_all: str | None = None
    gap_png: str | None = None
    overlap_accuracy: str | None = None  # overlap/accuracy.csv: the fast overlap against the exact one
    coefficients: str | None = None
    comparison: str | None = None
    models: str | None = None
    shards_summary: str | None = None
    overlap_hist: str | None = None
    overlap_keys: Sequence[str] = ()
    overlap_roles: Sequence[str] = ()
    overlap_npy: Sequence[str] = ()
    overlap_png: Sequence[str] = ()
    nets: Sequence[str] = ()
    train_logs: Sequence[str] = ()
    loss_pngs: Sequence[str] = ()
    siamese_timings: Sequence[str] = ()  # models/siamese/<net>/timing.json, in the order of `nets`
    siamese_validation: Sequence[str] = ()  # models/siamese/<net>/validation.csv (rule validate_siamese)
    import_keys: Sequence[str] = ()
    imports: Sequence[str] = ()
    meta: Sequence[str] = ()
    posenet_rooms: Sequence[str] = ()
    posenet_tables: Sequence[str] = ()
    posenet_cdfs: Sequence[str] = ()
    posenet_fig5s: Sequence[str] = ()
    posenet_timings: Sequence[str] = ()  # posenet/<room>/timing.csv (Table II's times), in the order of the rooms
    scans: Sequence[str] = ()  # the scans' names (config `scans:`)
    scan_runs: Sequence[str] = ()  # scans/<scan>/reloc folders, in the order of `scans`
    scan_tops: Sequence[str] = ()  # scans/<scan>/top.png
    scan_cdfs: Sequence[str] = ()  # scans/<scan>/cdf.png
    other_roles: dict = field(default_factory=dict)  # key -> role of sequences without overlap (PoseNet)
    per_sequence: Sequence[str] = ()  # joint/per_sequence/<seq>.csv: the model comparison refitted per sequence


class Doc:
    """Markdown being written, with paths made relative to the report's folder."""

    def __init__(self, out_md: str | Path):
        self.base = Path(out_md).resolve().parent
        self.lines: list[str] = []

    def rel(self, p: str | Path) -> str:
        return Path(os.path.relpath(Path(p).resolve(), self.base)).as_posix()

    def add(self, *lines: str) -> None:
        self.lines.extend(lines)

    def h(self, level: int, text: str) -> None:
        self.add("", "#" * level + " " + text, "")

    def img(self, p, alt: str, width: int | None = None) -> None:
        if p and Path(p).exists():
            if width:
                self.add(f'<img src="{self.rel(p)}" alt="{alt}" width="{width}">')
            else:
                self.add(f"![{alt}]({self.rel(p)})")
        else:
            self.add(f"*({alt}: not produced in this run)*")

    def link(self, p, text: str | None = None) -> str:
        return f"[{text or Path(p).name}]({self.rel(p)})"

    def text(self) -> str:
        return "\n".join(self.lines).strip() + "\n"
