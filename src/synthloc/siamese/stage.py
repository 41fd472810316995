"""The workflow's entry to the Siamese stage: `train` (workflow/scripts/train_siamese.py).

`train` reads the `siamese` block as `Settings` (schema defaults filled in), opens the train and validation pair
sets, runs a `Trainer` to the configured number of iterations (resuming from checkpoints when there are some)
and writes the outputs (model.pt, train_log.csv and loss.png, reproducible byte for byte on the CPU, the
wall-clock timings in timing.json beside them, and init.pt: the branch at its seeded initialisation); it
restores torch's deterministic-algorithms flag afterwards, since the trainer sets it for the run. It holds the
checkpoint folder's lock (`synthloc.folder_lock`) for the whole job, so a second trainer of the same net (a second
Snakemake in the same working directory) stops at once instead of writing the same checkpoints.
"""

from __future__ import annotations

import logging
from contextlib import contextmanager
from pathlib import Path

from .. import folder_lock
from ..contracts.shards import PairSet
from ..utils import resolve_device
from .outputs import INIT_FILE, TIMING_FILE
from .settings import Settings
from .trainer import Trainer

log = logging.getLogger("synthloc.siamese")


def train(
    net: str,
    cfg: dict | Settings,
    train_dir,
    val_dir,
    frames: dict,
    model_path,
    log_csv,
    loss_png,
    ckpt_dir,
    seed: int,
    device: str = "auto",
    workers: int | None = None,
    config_for_meta: dict | None = None,
    stop_after: int | None = None,
    timing_json=None,
    init_path=None,
) -> dict | None:
    """Train the `net` ("depth" on HHA frames, "rgb" on RGB frames) Siamese net; write model, log and plot.

    cfg: the `siamese` block as this net trains with it (`net_config`), or its `Settings`.
    frames: trajectory id -> its frames file of the net's modality (both splits). timing_json: where the
    timings go (default: timing.json beside `model_path`). init_path: where the branch at its seeded
    initialisation goes, in model.pt's format (default: init.pt beside `model_path`). Returns the final
    metrics, or None when `stop_after` ended the run early (no outputs written).
    """
    cfg = Settings.from_config(cfg)
    with folder_lock.hold(ckpt_dir, f"Siamese {net} training"), _restoring_determinism():
        size = int(cfg.input_size)
        train_set = PairSet(train_dir, frames, size)
        val_set = PairSet(val_dir, frames, size)
        log.info(
            "siamese %s: %d training pairs (%d positive) in %d trajectories, %d validation pairs; device %s",
            net,
            len(train_set),
            int(train_set.label.sum()),
            len(train_set.trajectories),
            len(val_set),
            resolve_device(device),
        )
        trainer = Trainer(net, cfg, train_set, val_set, ckpt_dir, seed, device, config_for_meta)
        done = trainer.run(workers=int(cfg.workers if workers is None else workers), stop_after=stop_after)
        if not done:
            return None
        timing = Path(model_path).with_name(TIMING_FILE) if timing_json is None else timing_json
        init = Path(model_path).with_name(INIT_FILE) if init_path is None else init_path
        trainer.write_outputs(model_path, log_csv, loss_png, timing, init)
        final, untrained = trainer.state.rows[-1], trainer.state.rows[0]
        log.info(
            "siamese %s done: %d iterations in %.0f s, val ROC-AUC %.3f (untrained %.3f), val accuracy %.3f",
            net,
            trainer.state.iteration,
            trainer.state.seconds,
            final["val_auc"],
            untrained["val_auc"],
            final["val_accuracy"],
        )
        return final


@contextmanager
def _restoring_determinism():
    """The trainer turns torch's deterministic algorithms on for its run; give the caller its flag back."""
    import torch

    previous = torch.are_deterministic_algorithms_enabled()
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(previous)


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule train_siamese: the `conf["net"]` Siamese net trained on the pair shards `train` / `val` over the
    frames files `frames` (in the order of `ids`): model.pt, init.pt, the log, its plot and timing.json."""
    train(
        conf["net"],
        dict(conf["siamese"]),
        inputs.train,
        inputs.val,
        dict(zip(conf["ids"], inputs.frames)),
        outputs.model,
        outputs.log,
        outputs.png,
        conf["ckpt"],
        seed=int(conf["seed"]),
        device=conf["device"],
        config_for_meta={"seed": conf["seed"], "device": conf["device"]},
        timing_json=outputs.timing,
        init_path=outputs.get("init"),  # None: init.pt beside model.pt
    )
