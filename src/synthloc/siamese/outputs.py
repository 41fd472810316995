"""What a finished Siamese run leaves behind, and how later stages read it: model.pt, train_log.csv, loss.png,
the side file timing.json, and init.pt (the same branch at its seeded initialisation, for the Depth-untrained
baseline).

`model.pt` is {"format", "state_dict", "meta"}; the meta records the AlexNet constructor arguments, the modality
and the input size, so `load_model` (the descriptors stage's way in) rebuilds the branch without the training
configuration, and holds the last validation row (`final`) beside that of iteration 0 (`untrained_val`: init.pt on the
same pairs), and refuses a file of another format with a clear error. It is read by
`weights_io.load_torch_file` (torch's weights-only loader: tensors and plain data), so a planted file runs no
code. `init.pt` has model.pt's format; its meta is model.pt's with `iterations: 0`, `untrained: true` and, as
`final`, the validation row of iteration 0.
model.pt, init.pt, train_log.csv and loss.png hold no wall-clock time, so a rerun with the same seed on the CPU
writes them byte for byte again (and the descriptors' meta.yaml, which records model.pt's SHA-256, with them);
the timings go to `timing.json` beside them (`write_timing`). All five files are written atomically.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..utils import SynthlocError, atomic_json, atomic_path, atomic_torch_save, atomic_write
from .model import build_branch

MODEL_FORMAT = "synthloc-siamese-1"
LOG_COLUMNS = (
    "iteration",
    "train_loss",
    "val_loss",
    "val_accuracy",
    "val_threshold",
    "val_auc",
    "lr",
)
TIMING_FILE = "timing.json"  # beside model.pt
INIT_FILE = "init.pt"  # beside model.pt: the untrained (seeded initial) weights


def save_model(path: str | Path, branch, meta: dict) -> None:
    """Write a trained branch as `model.pt`: {"format", "state_dict", "meta"} (meta must hold `arch_args`,
    `modality` and `input_size`, which `load_model` rebuilds the network from), atomically and reproducibly
    (`atomic_torch_save`)."""
    for k in ("arch_args", "modality", "input_size"):
        if k not in meta:
            raise ValueError(f"model meta lacks {k!r}")
    atomic_torch_save({"format": MODEL_FORMAT, "state_dict": branch.state_dict(), "meta": meta}, path)


def write_log(rows: list, path: str | Path) -> None:
    with atomic_write(path, "w") as fh:
        w = csv.DictWriter(fh, fieldnames=list(LOG_COLUMNS), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k) for k in LOG_COLUMNS})


def write_timing(timing: dict, path: str | Path) -> None:
    """The run's wall-clock timings as `timing.json`: {"net", "device", "precision" (the policy's label, e.g.
    "bf16 + channels-last"), "precision_reason", "iterations", "train_seconds", "images_per_s", "log":
    [{"iteration", "elapsed_s", "images_per_s"} per train_log.csv row]} (seconds of training steps, validation
    excluded; images/s counts both images of a pair; None where undefined). The precision sits here beside the
    speed it bought, and in model.pt's meta."""
    atomic_json(timing, path)


def plot_loss(rows: list, path: str | Path, title: str) -> None:
    """Training and validation loss against iteration, with validation accuracy and ROC-AUC on a second axis and
    the untrained net's ROC-AUC (row 0) as a dotted line, the bar training must clear."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    it = [r["iteration"] for r in rows]
    fig, ax = plt.subplots(figsize=(6.5, 3.8), dpi=110)
    ax.plot(it, [r["train_loss"] for r in rows], "o-", ms=3, label="train loss")
    ax.plot(it, [r["val_loss"] for r in rows], "s-", ms=3, label="val loss")
    ax.set_xlabel("iteration")
    ax.set_ylabel("loss (train: siamese.loss; val: contrastive)")
    ax2 = ax.twinx()
    ax2.plot(it, [r["val_auc"] for r in rows], "^--", ms=3, color="tab:green", label="val ROC-AUC")
    ax2.plot(it, [r["val_accuracy"] for r in rows], "v--", ms=3, color="tab:red", label="val accuracy")
    if rows and rows[0]["iteration"] == 0 and np.isfinite(rows[0]["val_auc"]):
        u = rows[0]["val_auc"]
        ax2.axhline(u, color="tab:green", ls=":", lw=1, label=f"untrained val ROC-AUC {u:.3f}")
    ax2.set_ylim(0.4, 1.0)
    ax2.set_ylabel("validation")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="upper right")
    ax.set_title(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def load_model(path: str | Path, device="cpu"):
    """(branch in eval mode, meta) of a `model.pt` written by `train`, with clear errors: the AlexNet or the
    EfficientNet-Lite0 branch, as meta's `arch_args["backbone"]` records (none recorded: AlexNet)."""
    from ..nets.weights_io import load_torch_file

    path = Path(path)
    if not path.exists():
        raise SynthlocError(f"{path}: Siamese model not found (run the train_siamese rule)")
    obj = load_torch_file(path, "synthloc Siamese model")  # runs no code from the file
    if not isinstance(obj, dict) or obj.get("format") != MODEL_FORMAT:
        found = obj.get("format") if isinstance(obj, dict) else type(obj).__name__
        raise SynthlocError(f"{path}: not a synthloc Siamese model (format {found!r}, expected {MODEL_FORMAT!r})")
    meta = obj.get("meta")
    if not isinstance(meta, dict) or not isinstance(obj.get("state_dict"), dict):
        raise SynthlocError(f"{path}: not a synthloc Siamese model (no meta or state_dict)")
    try:
        branch = build_branch(meta["arch_args"])
        branch.load_state_dict(obj["state_dict"])
    except (RuntimeError, KeyError, TypeError, ValueError) as e:
        first = (str(e).strip().splitlines() or [""])[0][:300]
        raise SynthlocError(f"{path}: weights do not fit the recorded architecture ({first})") from None
    return branch.to(device).eval(), meta
