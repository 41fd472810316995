"""The summarise_posenet stage: the room's Table II and figures from its test sets' rows (`score`, one job per
test set, scores each).

`summarise` (one job per room) concatenates the test sets' rows into table2.csv and timing.csv and draws the CDF
figure and Fig. 5 (`figures`). Neither writes wall-clock times into table2.csv: they go to timing.csv.
"""

from __future__ import annotations

import logging
from pathlib import Path

import pandas as pd

from ..contracts.posenet import read_poses
from ..utils import SynthlocError, atomic_write
from . import data
from .figures import method_label, plot_cdf, plot_top_view
from .score import NN, TABLE_COLUMNS, TIMING_COLUMNS

log = logging.getLogger("synthloc.posenet")


def summarise(
    test_sets: list[str],
    table_paths: list[str],
    timing_paths: list[str],
    errors_paths: list[str],
    gt_paths: list[str],
    nn_paths: list[str],
    inputs: list[str],
    prediction_paths: list[list[str]],
    train_tsv: str | Path,
    table_out: str | Path,
    timing_out: str | Path,
    cdf_out: str | Path,
    fig5_out: str | Path,
    scene: str = "",
) -> pd.DataFrame:
    """The room's Table II (every test set's rows, in the order of `test_sets`), timing.csv and figures.

    Per test set k: its table (`table_paths[k]`), timing, errors, ground truth and nearest-neighbour predictions,
    and `prediction_paths[k]` the PoseNet predictions of each input (in the order of `inputs`)."""
    n = len(test_sets)
    for what, lst in (("tables", table_paths), ("timings", timing_paths), ("errors", errors_paths)):
        if len(lst) != n:
            raise SynthlocError(f"PoseNet summary of {scene}: {len(lst)} {what} for {n} test sets")
    table = pd.concat([pd.read_csv(p) for p in table_paths], ignore_index=True)
    missing = [c for c in TABLE_COLUMNS if c not in table.columns]
    if missing:
        raise SynthlocError(f"{table_paths[0]}: Table II lacks columns {missing}")
    with atomic_write(table_out, "w") as fh:
        table[TABLE_COLUMNS].to_csv(fh, index=False, float_format="%.6g")
    times = pd.concat([pd.read_csv(p) for p in timing_paths], ignore_index=True)
    with atomic_write(timing_out, "w") as fh:
        times[TIMING_COLUMNS].to_csv(fh, index=False, float_format="%.6g")
    errors = {s: pd.read_csv(p, sep="\t") for s, p in zip(test_sets, errors_paths)}
    plot_cdf(errors, cdf_out, scene)
    tops = {}
    for s, gtp, nnp, preds in zip(test_sets, gt_paths, nn_paths, prediction_paths):
        _, gt = read_poses(gtp)
        e = errors[s]
        dist = e.loc[e["method"] == NN, "train_dist_m"].to_numpy()
        shown = {method_label("PoseNet", k): read_poses(p)[1] for k, p in zip(inputs, preds)}
        shown[method_label(NN, "depth") + " (depth)"] = read_poses(nnp)[1]
        tops[s] = (gt, dist, shown)
    plot_top_view(data.targets(data.read_table(train_tsv)), tops, fig5_out, scene)
    return table


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule summarise_posenet: room `conf["scene"]`'s Table II, timing table, CDF and Fig. 5 from its test sets'
    rows (`test_sets` x `inputs`: `tables`, `timings`, `errors`, `groundtruths`, `nn`, `predictions`)."""
    sets, kinds = list(conf["test_sets"]), list(conf["inputs"])
    preds = list(inputs.predictions)
    summarise(
        sets,
        list(inputs.tables),
        list(inputs.timings),
        list(inputs.errors),
        list(inputs.groundtruths),
        list(inputs.nn),
        kinds,
        [preds[k * len(kinds) : (k + 1) * len(kinds)] for k in range(len(sets))],
        inputs.train,
        outputs.table,
        outputs.timing,
        outputs.cdf,
        outputs.fig5,
        scene=conf["scene"],
    )
