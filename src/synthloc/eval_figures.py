"""Figures of the place-recognition evaluation: best F1 per method (the paper's Fig. 2), precision-recall curves,
and best F1 against the revisit gap. Written atomically with matplotlib's Agg backend."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .utils import atomic_path


def plot_fig2(
    fscores: pd.DataFrame,
    path: str | Path,
    title: str = "Best F-score per method (Fig. 2)",
    protocol: str = "revisit",
    diffs: pd.DataFrame | None = None,
) -> None:
    """Grouped bars of best F1 per method for each sequence; bootstrap intervals; the all-positive floor dashed.

    With the paired differences `diffs` holding the paper's claim (rows `claim`: Depth and each joint model minus
    Intensity-ImageNet), a second panel below shows those differences of best F1 per sequence with their block
    intervals, every evaluation and real sequence, win or not."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    df = fscores[fscores["role"] == "evaluation"]
    if "protocol" in df:
        df = df[df["protocol"] == protocol]
    if df.empty:
        df = fscores
    keys = list(dict.fromkeys(df["key"]))
    methods = list(dict.fromkeys(df["method"]))
    labels = {m: df.loc[df["method"] == m, "label"].iloc[0] for m in methods}
    width = 0.8 / max(1, len(methods))
    claim = _claim_rows(diffs, protocol, keys)
    size = (min(20.0, max(6.0, 0.25 * len(keys) * len(methods) + 3.5)), 4.2 + (3.0 if len(claim) else 0.0))
    if len(claim):
        fig, (ax, ax2) = plt.subplots(2, 1, figsize=size, height_ratios=(4.2, 3.0))
    else:
        fig, ax = plt.subplots(figsize=size)
    cmap = plt.get_cmap("tab10")
    x = np.arange(len(keys))
    for k, m in enumerate(methods):
        sub = df[df["method"] == m].set_index("key").reindex(keys)
        y = sub["best_f1"].to_numpy(dtype=float)
        err = np.vstack([y - sub["best_f1_low"].to_numpy(float), sub["best_f1_high"].to_numpy(float) - y])
        err = np.where(np.isfinite(err), np.maximum(err, 0), 0)
        ax.bar(
            x - 0.4 + width * (k + 0.5),
            np.nan_to_num(y),
            width,
            yerr=err,
            capsize=2,
            color=cmap(k % 10),
            label=labels[m],
            error_kw={"lw": 0.8},
        )
    floors = df.drop_duplicates("key").set_index("key").reindex(keys)["floor_f1"].to_numpy(float)
    for xi, f in zip(x, floors):
        if np.isfinite(f):
            ax.hlines(f, xi - 0.45, xi + 0.45, colors="k", linestyles="--", lw=1.2)
        else:  # no pairs under this protocol: blank, and said so
            ax.text(xi, 0.5, "no pairs", ha="center", va="center", rotation=90, fontsize=7)
    ax.plot([], [], "k--", lw=1.2, label="all-positive floor 2p/(1+p)")
    ax.set_xticks(x)
    ax.set_xticklabels(keys, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("best F1")
    ax.set_ylim(0, 1.05)
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=2, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    if len(claim):
        _claim_panel(ax2, claim, keys, plt.get_cmap("Set2"))
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


def _claim_rows(diffs: pd.DataFrame | None, protocol: str, keys: list) -> pd.DataFrame:
    """The best-F1 rows of the paper's claim (`claim`) for one protocol and the sequences shown, the robust (MM)
    joint models only (the paper's; OLS stays in the tables); empty without."""
    if diffs is None or diffs.empty or "claim" not in diffs:
        return pd.DataFrame()
    d = diffs[diffs["claim"].astype(bool) & (diffs["metric"] == "best_f1") & diffs["key"].isin(keys)]
    d = d[~d["method"].astype(str).str.startswith("Joint-OLS")]
    return d[d["protocol"] == protocol] if "protocol" in d else d


def _claim_panel(ax, claim: pd.DataFrame, keys: list, cmap) -> None:
    """Bars of each claim comparison's best-F1 difference per sequence, its block interval, 0 marked; a win
    (interval clear of 0 by two Monte Carlo errors) gets '+', a loss '-'."""
    comps = list(dict.fromkeys(claim["comparison"]))
    width = 0.8 / max(1, len(comps))
    x = np.arange(len(keys))
    for k, c in enumerate(comps):
        sub = claim[claim["comparison"] == c].set_index("key").reindex(keys)
        y = sub["diff"].to_numpy(dtype=float)
        err = np.vstack([y - sub["low"].to_numpy(float), sub["high"].to_numpy(float) - y])
        err = np.where(np.isfinite(err), np.maximum(err, 0), 0)
        xs = x - 0.4 + width * (k + 0.5)
        ax.bar(xs, np.nan_to_num(y), width, yerr=err, capsize=2, color=cmap(k % 8), label=c, error_kw={"lw": 0.8})
        for xi, yi, w, lo in zip(xs, y, sub["win"].fillna(False), sub["loss"].fillna(False)):
            if bool(w) or bool(lo):
                ax.text(xi, np.nan_to_num(yi), "+" if bool(w) else "-", ha="center", va="bottom", fontsize=8)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xticks(x)
    ax.set_xticklabels(keys, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("best F1 difference")
    ax.set_title("The paper's claim: minus Intensity-ImageNet", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))


def _panels(n: int, height: float):
    """pyplot and a grid of up to 4 panels a row for n sequences (matplotlib's Agg backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = min(4, max(1, n))
    rows = max(1, int(np.ceil(n / cols)))
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, height * rows), squeeze=False)
    return plt, fig, axes


def _finish(plt, fig, axes, n: int, ncol: int, bottom: float, path: str | Path) -> None:
    """Blank the unused panels, one legend below them all, and write the PNG atomically."""
    for a in axes.ravel()[n:]:
        a.axis("off")
    handles, labels = [], []
    for a in axes.ravel()[:n]:  # the first panel with lines (a sequence without pairs has none)
        handles, labels = a.get_legend_handles_labels()
        if labels:
            break
    if labels:
        fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=min(ncol, len(labels)))
    fig.tight_layout(rect=(0, bottom + 0.02 * (len(labels) // ncol), 1, 1))
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def plot_pr(curves: pd.DataFrame, fscores: pd.DataFrame, path: str | Path, protocol: str = "revisit") -> None:
    """Precision-recall curves, one panel per sequence, one line per method (the best-F1 point marked)."""
    fscores = fscores[fscores["protocol"] == protocol]
    curves = curves[curves["protocol"] == protocol]
    keys = list(dict.fromkeys(fscores["key"]))
    methods = list(dict.fromkeys(fscores["method"]))
    plt, fig, axes = _panels(len(keys), 3.0)
    cmap = plt.get_cmap("tab10")
    for a, key in zip(axes.ravel(), keys):
        for k, m in enumerate(methods):
            c = curves[(curves["key"] == key) & (curves["method"] == m)].sort_values("recall")
            if c.empty:
                continue
            a.plot(c["recall"], c["precision"], color=cmap(k % 10), lw=1, label=m)
            r = fscores[(fscores["key"] == key) & (fscores["method"] == m)].iloc[0]
            a.plot([r["best_recall"]], [r["best_precision"]], "o", color=cmap(k % 10), ms=3)
        role = fscores.loc[fscores["key"] == key, "role"].iloc[0]
        p = fscores.loc[fscores["key"] == key, "positive_rate"].iloc[0]
        if not (fscores.loc[fscores["key"] == key, "n_pairs"] > 0).any():
            _no_pairs(a, protocol)
        a.axhline(p, color="0.6", lw=0.8, ls=":")
        a.set_title(f"{key} ({role}, {protocol})", fontsize=8)
        a.set_xlim(0, 1)
        a.set_ylim(0, 1.02)
        a.set_xlabel("recall", fontsize=7)
        a.set_ylabel("precision", fontsize=7)
        a.tick_params(labelsize=6)
    _finish(plt, fig, axes, len(keys), 4, 0.08, path)


def _no_pairs(ax, protocol: str) -> None:
    """Say on a panel that its sequence has no pairs under `protocol` (instead of an empty plot)."""
    what = "farther apart than the revisit gap" if protocol == "revisit" else "at least 2 frames apart"
    ax.text(0.5, 0.5, f"no pairs {what}", ha="center", va="center", fontsize=7, transform=ax.transAxes)


def plot_gap_curve(curve: pd.DataFrame, gap_s: float, path: str | Path) -> None:
    """Best F1 against the revisit gap, one panel per sequence, one line per method, the floor dashed and the
    chosen gap marked: how each method holds up as the pairs it gets for free are taken away. Without a single
    pair at any gap (sequences of 1 or 2 frames) the figure is one panel that says so."""
    if curve.empty:
        plt, fig, axes = _panels(1, 2.9)
        _no_pairs(axes[0, 0], "all_pairs")
        _finish(plt, fig, axes, 1, 5, 0.1, path)
        return
    keys = list(dict.fromkeys(curve["key"]))
    methods = list(dict.fromkeys(curve["method"]))
    plt, fig, axes = _panels(len(keys), 2.9)
    cmap = plt.get_cmap("tab20")
    for a, key in zip(axes.ravel(), keys):
        c = curve[curve["key"] == key]
        for k, m in enumerate(methods):
            cm = c[c["method"] == m].sort_values("gap_s")
            a.plot(cm["gap_s"], cm["best_f1"], color=cmap(k % 20), lw=1, label=m)
        fl = c.drop_duplicates("gap_s").sort_values("gap_s")
        a.plot(fl["gap_s"], fl["floor_f1"], "k--", lw=1, label="all-positive floor")
        a.axvline(gap_s, color="0.5", lw=0.8, ls=":")
        a.set_title(key, fontsize=8)
        a.set_xlabel("revisit gap (s)", fontsize=7)
        a.set_ylabel("best F1", fontsize=7)
        a.set_ylim(0, 1.02)
        a.tick_params(labelsize=6)
    _finish(plt, fig, axes, len(keys), 5, 0.1, path)
