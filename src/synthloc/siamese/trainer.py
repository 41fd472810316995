"""The Siamese training loop: `Trainer` builds the branch and its solver, resumes, steps, validates, saves.

SGD with momentum from scratch (He-normal initialisation; the paper's Caffe solver settings are not given; or the
ImageNet EfficientNet-Lite0 with `siamese.init: imagenet`), weight decay on weights only, the learning rate of
`lr_at` (linear warm-up, then steps), and the loss of `siamese.loss` (`_loss`: contrastive on the batch's pairs,
or a ranking loss over the known labels between all its images, which are a function of t like the batch). The
forward passes run as the `siamese.precision` / `siamese.channels_last` policy says (`synthloc.precision`: fp32,
bf16 autocast on a CPU with native bf16, CUDA mixed precision on a GPU); the losses, the distances and the SGD
state stay fp32, and the policy used is recorded in model.pt's meta and timing.json.

Reproducibility and restarts: the initial weights are drawn from (seed, net), the batch of iteration t from
(seed, t) (`IterationBatches`), dropout is reseeded from (seed, t) before every step and the augmentation flip is
drawn from (seed, t). Training is thus a pure function of the configuration, and since a checkpoint holds the
weights, the optimiser, the grad scaler and the `TrainState`, resuming from the checkpoint of iteration k gives the
same weights as never stopping (on the CPU, with the same threads and versions; on a GPU up to cuDNN's
nondeterminism). A checkpoint records torch's thread count and a resume with another count warns: CPU kernels
split their sums by thread, so the last bits of the weights follow the count. Wall-clock time is kept apart from
the logged metrics (`TrainState.timing`, written to timing.json), so that the outputs of a rerun compare byte for
byte. init.pt, the untrained baseline, holds the
weights of `initial_branch` (rebuilt from (seed, net) at the end, in a forked generator: training is untouched).

Interruptions: the loop runs inside `interrupt.stoppable()`, so SIGINT / SIGTERM end it after the current step with
a checkpoint of that step and an `Interrupted` (one line; the rerun resumes there).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import interrupt
from .. import precision as slprecision
from ..contracts.shards import PairSet
from ..utils import SynthlocError, progress, resolve_device, stable_seed
from .checkpoint import checkpoints, fingerprint, load_checkpoint, pairs_digest, plain, save_checkpoint
from .data import IterationBatches, make_loader
from .losses import BatchLabels, ranking_loss
from .model import (
    MODALITY_OF_NET,
    NORM_MEAN,
    NORM_SCALE,
    arch_args,
    autocast,
    build_branch,
    contrastive_loss,
    embedding_metric,
    init_weights,
    normalise,
    pair_forward,
)
from .outputs import INIT_FILE, MODEL_FORMAT, plot_loss, save_model, write_log, write_timing
from .settings import Settings
from .validation import Evaluator

log = logging.getLogger("synthloc.siamese")


def lr_at(t: int, cfg: Settings) -> float:
    """Learning rate of iteration t: linear warm-up over `warmup` iterations, then x `lr_gamma` at each of
    the `lr_steps` (fractions of `iterations`)."""
    lr = float(cfg.lr)
    warm = int(cfg.warmup)
    if warm > 0 and t < warm:
        lr *= (t + 1) / warm
    for f in cfg.lr_steps:
        if t >= int(round(f * cfg.iterations)):
            lr *= float(cfg.lr_gamma)
    return lr


def initial_branch(arch: dict, seed: int, net: str, init: str = "random"):
    """The branch at its initialisation, a pure function of (arch, seed, net, init): what training starts from.

    Seeds torch's global generator from (seed, net) and draws the weights from it (`init_weights`); with `init`
    "imagenet" the EfficientNet backbone then takes the wheel's ImageNet weights (the embedding stays seeded).
    `Trainer` builds its branch with it, and `Trainer.write_outputs` rebuilds the same weights for init.pt.
    """
    import torch

    torch.manual_seed(stable_seed(seed, "siamese", net, "init"))
    branch = build_branch(arch)
    init_weights(branch)
    if init == "imagenet":
        from .effnet_branch import load_imagenet

        load_imagenet(branch)
    return branch


ARCHITECTURE = {
    "alexnet": "AlexNet (CaffeNet layout)",
    "efficientnet_lite0": "EfficientNet-Lite0 + linear embedding",
}


def _changed_keys(cfg: Settings) -> dict:
    """The backbone / loss keys that differ from the schema's defaults, for the checkpoint fingerprint: a run of
    the defaults keeps the fingerprint (and the checkpoints) it had before these keys existed."""
    default = Settings.from_config({})
    names = (
        "backbone",
        "init",
        "loss",
        "triplet_margin",
        "triplet_mining",
        "ms_alpha",
        "ms_beta",
        "ms_lambda",
        "ms_epsilon",
        "cross_room_negatives",
    )
    return {k: getattr(cfg, k) for k in names if getattr(cfg, k) != getattr(default, k)}


def _set_determinism(device) -> None:
    import torch

    torch.use_deterministic_algorithms(device.type == "cpu", warn_only=True)
    if device.type == "cuda":
        torch.backends.cudnn.benchmark = False


@dataclass
class TrainState:
    """Everything that must survive a restart besides the weights and optimiser. `rows` are train_log.csv's
    (deterministic), `timing` their wall-clock companions {"iteration", "elapsed_s", "images_per_s"}."""

    iteration: int = 0
    rows: list = field(default_factory=list)
    window: list = field(default_factory=list)
    images: int = 0
    seconds: float = 0.0
    timing: list = field(default_factory=list)

    def split_timings(self) -> None:
        """Move the timings that checkpoints written before timing.json kept in the log rows into `timing`."""
        if self.timing or not any("elapsed_s" in r for r in self.rows):
            return
        for r in self.rows:
            elapsed, rate = r.pop("elapsed_s", None), r.pop("images_per_s", None)
            self.timing.append({"iteration": r["iteration"], "elapsed_s": elapsed, "images_per_s": _finite(rate)})


def _finite(x):
    """x, or None when it is missing or not finite (JSON has no NaN)."""
    return None if x is None or not np.isfinite(x) else x


def _param_groups(branch, weight_decay: float) -> list:
    """Weight decay on weights only (not biases), as Caffe's usual decay_mult: 0 on biases."""
    decay = [p for n, p in branch.named_parameters() if not n.endswith("bias")]
    no_decay = [p for n, p in branch.named_parameters() if n.endswith("bias")]
    return [{"params": decay, "weight_decay": weight_decay}, {"params": no_decay, "weight_decay": 0.0}]


class Trainer:
    """One Siamese training run (see the module docstring); `run()` resumes from the newest checkpoint."""

    def __init__(
        self,
        net: str,
        cfg: Settings,
        train: PairSet,
        val: PairSet,
        ckpt_dir: str | Path,
        seed: int,
        device: str = "auto",
        config_for_meta: dict | None = None,
    ):
        import torch

        if net not in MODALITY_OF_NET:
            raise SynthlocError(f"unknown Siamese net {net!r} (expected depth or rgb)")
        self.net, self.cfg, self.train_set, self.val_set, self.seed = net, cfg, train, val, int(seed)
        self.ckpt_dir = Path(ckpt_dir)
        self.device = resolve_device(device)
        self.iterations = int(cfg.iterations)
        self.arch = arch_args(cfg)
        _set_determinism(self.device)
        self.policy = slprecision.resolve("siamese", cfg.precision, cfg.channels_last, self.device)
        log.info("siamese %s: forward passes in %s (%s)", net, self.policy.label(), self.policy.reason)
        self.branch = initial_branch(self.arch, self.seed, net, cfg.init)
        if self.policy.channels_last:
            self.branch.to(self.device, memory_format=self.policy.memory_format)
        else:
            self.branch.to(self.device)
        self.opt = torch.optim.SGD(
            _param_groups(self.branch, float(cfg.weight_decay)), lr=float(cfg.lr), momentum=float(cfg.momentum)
        )
        self.scaler = torch.amp.GradScaler("cuda", enabled=self.policy.grad_scaler)
        self.state = TrainState()
        self.meta_config = config_for_meta or {}
        keys = (
            "input_size",
            "width",
            "embedding_dim",
            "margin",
            "positive_overlap",
            "iterations",
            "batch_size",
            "lr",
            "momentum",
            "weight_decay",
            "warmup",
            "lr_steps",
            "lr_gamma",
            "lrn",
            "dropout",
            "augment",
            "val_every",
            "val_pairs",
            "threshold_pairs",
        )
        self.fingerprint = fingerprint(
            {
                "net": net,
                "seed": self.seed,
                "device": self.device.type,
                "pairs": pairs_digest(train, val),
                **{k: getattr(cfg, k) for k in keys},
                # the resolved policy: a checkpoint of another precision or format is not resumed
                "precision": self.policy.precision,
                "channels_last": self.policy.channels_last,
                **_changed_keys(cfg),
            }
        )
        self.metric = embedding_metric(cfg.loss)
        self.labels = None if cfg.loss == "contrastive" else BatchLabels(train, cfg.cross_room_negatives)
        self.batch_rows = IterationBatches(len(train), int(cfg.batch_size), self.seed, 0, self.iterations)
        self.evaluate = Evaluator.create(
            train,
            val,
            int(cfg.threshold_pairs),
            int(cfg.val_pairs),
            self.seed,
            float(cfg.margin),
            self.device,
            slprecision.resolve("siamese", cfg.precision, cfg.channels_last, self.device, phase="inference"),
            self.metric,
        )

    # -- checkpoints ------------------------------------------------------------------------------------
    def _payload(self) -> dict:
        """Tensors and plain values only (`plain`): what `load_checkpoint` reads with weights_only=True."""
        import torch

        return {
            "fingerprint": self.fingerprint,
            "iteration": self.state.iteration,
            "threads": torch.get_num_threads(),
            "model": self.branch.state_dict(),
            "optimizer": self.opt.state_dict(),
            "scaler": plain(self.scaler.state_dict()),
            "state": plain(self.state.__dict__),
        }

    def save(self) -> Path:
        path = self.ckpt_dir / f"iter_{self.state.iteration:07d}.pt"
        save_checkpoint(path, self._payload())
        keep = max(1, int(self.cfg.keep_checkpoints))
        for _, old in checkpoints(self.ckpt_dir)[:-keep]:
            old.unlink(missing_ok=True)
        return path

    def resume(self) -> bool:
        """Load the newest checkpoint of this configuration; discard checkpoints of another one."""
        found = checkpoints(self.ckpt_dir)
        if not found:
            return False
        it, path = found[-1]
        ck = load_checkpoint(path)
        if ck.get("fingerprint") != self.fingerprint:
            log.warning(
                "%s: checkpoints from a different configuration or pair set; discarding %d and starting from scratch",
                self.ckpt_dir,
                len(found),
            )
            for _, p in found:
                p.unlink(missing_ok=True)
            return False
        try:
            self.branch.load_state_dict(ck["model"])
            self.opt.load_state_dict(ck["optimizer"])
            self.scaler.load_state_dict(ck["scaler"])
        except (KeyError, RuntimeError, ValueError) as e:
            raise SynthlocError(f"{path}: checkpoint does not fit the network ({e})") from None
        self.state = TrainState(**ck["state"])
        self.state.split_timings()
        log.info("resumed from %s (iteration %d of %d)", path, self.state.iteration, self.iterations)
        self._warn_threads(path, ck.get("threads"))
        return True

    def _warn_threads(self, path: Path, written_with: int | None) -> None:
        """One warning when this resume runs with another torch thread count than wrote the checkpoint: CPU
        kernels split their sums by thread, so the weights will differ slightly from an uninterrupted run's."""
        import torch

        now = torch.get_num_threads()
        if written_with is not None and int(written_with) != now and self.device.type == "cpu":
            log.warning(
                "%s was written with %d torch threads, this resume runs with %d: the weights will differ slightly "
                "from an uninterrupted run's (resume with the same --cores / threads to repeat it exactly)",
                path,
                int(written_with),
                now,
            )

    # -- the loop ----------------------------------------------------------------------------------------
    def _augment(self, a, b, t: int):
        """Flip both images of a pair left-right together (a mirrored room is a valid room), p = 0.5,
        drawn from (seed, t)."""
        import torch

        g = torch.Generator().manual_seed(stable_seed(self.seed, "siamese-augment", t))
        flip = (torch.rand(a.shape[0], generator=g) < 0.5).to(a.device)
        a = torch.where(flip[:, None, None, None], a.flip(-1), a)
        b = torch.where(flip[:, None, None, None], b.flip(-1), b)
        return a, b

    def step(self, t: int, a, b, y) -> float:
        import torch

        torch.manual_seed(stable_seed(self.seed, "siamese-dropout", t))
        for g in self.opt.param_groups:
            g["lr"] = lr_at(t, self.cfg)
        cl = self.policy.channels_last
        a = normalise(a.to(self.device, non_blocking=True), cl)
        b = normalise(b.to(self.device, non_blocking=True), cl)
        y = y.to(self.device, non_blocking=True)
        if self.cfg.augment:
            a, b = self._augment(a, b, t)
        self.opt.zero_grad(set_to_none=True)
        with autocast(self.device, self.policy):
            e1, e2 = pair_forward(self.branch, a, b)
        loss = self._loss(t, e1, e2, y)
        if not torch.isfinite(loss):
            raise SynthlocError(
                f"siamese ({self.net}): the loss became {loss.item()} at iteration {t}; lower "
                f"siamese.lr (now {self.cfg.lr})"
            )
        self.scaler.scale(loss).backward()
        self.scaler.step(self.opt)
        self.scaler.update()
        return float(loss.item())

    def _loss(self, t: int, e1, e2, y):
        """The configured loss of iteration t's embeddings, in fp32: contrastive on the batch's pairs, or a
        ranking loss over the known labels between all the batch's images (`losses.BatchLabels`)."""
        import torch

        if self.labels is None:
            return contrastive_loss(e1.float(), e2.float(), y, float(self.cfg.margin))
        labels = torch.from_numpy(self.labels.matrix(self.batch_rows.rows(t))).to(self.device)
        return ranking_loss(self.cfg, e1, e2, labels)

    def _log_row(self, t: int) -> dict:
        m = self.evaluate(self.branch)
        s = self.state
        row = {
            "iteration": t,
            "train_loss": float(np.mean(s.window)) if s.window else float("nan"),
            **m,
            "lr": lr_at(max(t - 1, 0), self.cfg),
        }
        s.rows.append(row)
        rate = round(s.images / s.seconds, 1) if s.seconds > 0 else None
        s.timing.append({"iteration": t, "elapsed_s": round(s.seconds, 2), "images_per_s": rate})
        s.window = []
        log.info(
            "iteration %d: train loss %.4f, val loss %.4f, val accuracy %.3f, val ROC-AUC %.3f",
            t,
            row["train_loss"],
            row["val_loss"],
            row["val_accuracy"],
            row["val_auc"],
        )
        return row

    def run(self, workers: int = 0, stop_after: int | None = None) -> bool:
        """Train to `iterations` (resuming when possible). `stop_after` ends the run after that many iterations
        as a kill would (no outputs; checkpoints as usual): for tests. Returns True when training finished."""
        self.resume()
        start, stop = self.state.iteration, self.iterations
        if stop_after is not None:
            stop = min(stop, int(stop_after))
        batches = IterationBatches(len(self.train_set), int(self.cfg.batch_size), self.seed, start, stop)
        loader = make_loader(self.train_set, batches, workers, self.device.type == "cuda")
        every_ck, every_val = int(self.cfg.checkpoint_every), int(self.cfg.val_every)
        if start == 0 and not self.state.rows:
            self._log_row(0)  # the untrained net: what training adds is measured against it
        self.branch.train()
        bar = progress(total=self.iterations, initial=start, desc=f"siamese {self.net}")
        self._loop(loader, start, bar, every_val, every_ck)
        bar.close()
        return self.state.iteration >= self.iterations

    def _loop(self, loader, t: int, bar, every_val: int, every_ck: int) -> None:
        """The steps from iteration t on: log rows, checkpoints, and a stop at a step boundary on a signal (the
        loop's iterator lives on the frame's stack, not in a local, so a stop drops it, and ends the DataLoader's
        workers, as it unwinds)."""
        with interrupt.stoppable():
            tic = time.perf_counter()
            for a, b, y in loader:
                loss = self.step(t, a, b, y)
                t += 1
                now = time.perf_counter()
                self.state.seconds += now - tic
                self.state.images += 2 * len(y)
                self.state.window.append(loss)
                self.state.iteration = t
                if t % every_val == 0 or t == self.iterations:
                    self._log_row(t)
                saved = t % every_ck == 0 or t == self.iterations
                if saved:
                    self.save()
                bar.update(1)
                bar.set_postfix(loss=f"{loss:.4f}", refresh=False)
                if interrupt.requested():
                    self._stop(saved)
                tic = time.perf_counter()

    def _stop(self, saved: bool) -> None:
        """A signal asked the loop to stop: checkpoint this step (unless just done) and raise `Interrupted`."""
        path = self.ckpt_dir / f"iter_{self.state.iteration:07d}.pt" if saved else self.save()
        raise interrupt.stop(
            f"siamese {self.net}",
            f"checkpoint {path} (iteration {self.state.iteration} of {self.iterations}); run again to resume",
        )

    # -- outputs -----------------------------------------------------------------------------------------
    def meta(self) -> dict:
        import torch

        final = self.state.rows[-1] if self.state.rows else {}
        return {
            "format": MODEL_FORMAT,
            "net": self.net,
            "modality": MODALITY_OF_NET[self.net],
            "architecture": ARCHITECTURE[self.arch["backbone"]],
            "init": self.cfg.init,
            "loss": self.cfg.loss,
            "metric": self.metric,
            "arch_args": self.arch,
            "input_size": self.arch["input_size"],
            "normalisation": {
                "mean": NORM_MEAN,
                "scale": NORM_SCALE,
                "formula": "(uint8 HxWx3 -> CHW float - 128) / 64",
            },
            "iterations": self.state.iteration,
            "device": self.device.type,
            "amp": self.policy.precision != "fp32",
            "precision": self.policy.meta(),
            "fingerprint": self.fingerprint,
            "siamese": self.cfg.as_dict(),
            "config": self.meta_config,
            "final": final,
            "untrained_val": self.state.rows[0] if self.state.rows else {},  # iteration 0: init.pt on the same pairs
            "train_pairs": len(self.train_set),
            "val_pairs_evaluated": int(len(self.evaluate.val_rows)),
            "torch": str(torch.__version__),
        }

    def timing(self) -> dict:
        """timing.json's content (`outputs.write_timing`): the wall-clock side of the run, out of model.pt."""
        s = self.state
        return {
            "net": self.net,
            "device": self.device.type,
            "precision": self.policy.label(),
            "precision_reason": self.policy.reason,
            "iterations": s.iteration,
            "train_seconds": round(s.seconds, 1),
            "images_per_s": round(s.images / s.seconds, 1) if s.seconds > 0 else None,
            "log": list(s.timing),
        }

    def init_meta(self) -> dict:
        """init.pt's meta: model.pt's with `iterations: 0`, `untrained: true` and, as `final`, train_log.csv's
        row 0 (the validation of these very weights)."""
        return {
            **self.meta(),
            "iterations": 0,
            "untrained": True,
            "final": self.state.rows[0] if self.state.rows else {},
        }

    def write_init(self, path) -> None:
        """Write the branch at its seeded initialisation as `path` (model.pt's format, `init_meta`): the
        Depth-untrained baseline, what training adds is measured against it.

        The weights are rebuilt from (seed, net) (`initial_branch`) inside a forked generator, so neither the
        trained branch nor the caller's torch generator is touched: model.pt is the same with or without it.
        """
        import torch

        with torch.random.fork_rng(devices=[]):
            branch = initial_branch(self.arch, self.seed, self.net, self.cfg.init)
        save_model(path, branch, self.init_meta())

    def write_outputs(self, model_path, log_csv, loss_png, timing_json, init_path=None) -> None:
        """model.pt, train_log.csv, loss.png, timing.json and init.pt (default: `INIT_FILE` beside model.pt)."""
        save_model(model_path, self.branch, self.meta())
        write_log(self.state.rows, log_csv)
        plot_loss(self.state.rows, loss_png, f"Siamese {self.net} ({MODALITY_OF_NET[self.net]})")
        write_timing(self.timing(), timing_json)
        self.write_init(Path(model_path).with_name(INIT_FILE) if init_path is None else init_path)
