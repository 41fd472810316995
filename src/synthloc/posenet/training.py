"""PoseNet training: the paper's loss, its solver or the CPU default's, and the saved model.

Loss (Li et al. 2016 eq. 1-2, Caffe's Euclidean loss, made blind to the quaternion's sign): per head Ex + beta Eq
with Ex = 1/(2N) sum ||x_hat - x||^2, Eq = 1/(2N) sum min(||q_hat - q||^2, ||q_hat + q||^2), q_hat as the network
outputs it (unnormalised), beta = 300; heads weighted 0.3 / 0.3 / 1 (aux1, aux2, final). q and -q are one rotation:
the paper's Eq charges a prediction for the target's sign, so targets forced to qw >= 0 flip sign wherever a
trajectory crosses qw = 0 and the regressor must fit that seam. The minimum over both signs (`quat_loss`) is the
paper's term whenever q_hat lies on the target's side (<q_hat, q> >= 0, where it is exactly eq. 2, so beta keeps its
meaning and scale), equal for q and -q, and continuous in the rotation; a geodesic or rotation-matrix loss would
also be sign-free but would change the weighting that beta balances.

Every input of a run uses the same seed, so the same initial weights (up to the first layer's input channels),
batch order, crops and learning-rate schedule.

Precision (`posenet.precision`, `posenet.channels_last`; `synthloc.precision`): the forward passes run in fp32,
bf16 autocast (auto on a CPU with native bf16) or CUDA mixed precision (auto on a GPU); the loss and the Adam /
SGD state stay fp32. The policy used is recorded in model.pt's meta (`precision`) and train_timing.json, and
inference re-resolves the model's configured policy on its own device (`inference_policy`).

model.pt (weights and meta) and train_log.csv hold no wall-clock time, so a rerun with the same seed on the CPU
writes them byte for byte again; the timings go to the side file train_timing.json beside them (`TRAIN_TIMING`),
which evaluation folds into the input's timing.json.

Interruptions: the loop runs inside `interrupt.stoppable()`, so SIGINT / SIGTERM end it after the current step with
one line. PoseNet keeps no checkpoints (its jobs are short and one per core), so the rerun trains it from the start.
"""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path

import numpy as np
import torch

from .. import interrupt
from .. import precision as slprecision
from .. import schema as slschema
from ..contracts.posenet import NON_TRAINING_KEYS
from ..nets.googlenet import PoseNet, load_googlenet_weights
from ..nets.weights_io import load_torch_file
from ..utils import SynthlocError, atomic_json, atomic_torch_save, atomic_write, progress, resolve_device, stable_seed
from . import data

log = logging.getLogger("synthloc.posenet")

TRAIN_TIMING = "train_timing.json"  # beside model.pt
LOG_HEADER = "iteration,epoch,lr,loss,final_ex,final_eq"


def quat_loss(q_hat: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """Per-sample squared quaternion error blind to the target's sign: min(||q_hat - q||^2, ||q_hat + q||^2), (N,).

    Why the minimum over both signs (see the module docstring): it equals the paper's ||q_hat - q||^2 whenever
    <q_hat, q> >= 0, so beta weighs it as in eq. 2, and it is the same for q and -q, so a target's sign (qw >= 0 or
    any other convention) puts no seam into the function the network fits. Its one kink, where <q_hat, q> = 0
    (q_hat 180 degrees from the target), is a set of measure zero that training does not sit on.
    """
    q_hat = q_hat.float()
    minus = ((q_hat - q) ** 2).sum(dim=1)
    plus = ((q_hat + q) ** 2).sum(dim=1)
    return torch.minimum(minus, plus)


def posenet_loss(
    heads, xyz: torch.Tensor, q: torch.Tensor, beta: float = 300.0, weights=(0.3, 0.3, 1.0)
) -> tuple[torch.Tensor, torch.Tensor]:
    """Weighted sum over heads of Ex + beta Eq, and the detached (heads, 2) tensor of (Ex, Eq) per head.

    Ex = 1/(2N) sum ||x_hat - x||^2 and Eq = 1/(2N) sum `quat_loss` (sign-invariant). `heads` is a list of
    (xyz_hat (N, 3), q_hat (N, 4)); with fewer heads than weights (eval mode: only the final head) the last weights
    are used.
    """
    w = list(weights)[-len(heads) :]
    n = xyz.shape[0]
    total = xyz.new_zeros(())
    parts = []
    for wk, (xh, qh) in zip(w, heads):
        ex = ((xh.float() - xyz) ** 2).sum() / (2 * n)
        eq = quat_loss(qh, q).sum() / (2 * n)
        total = total + wk * (ex + beta * eq)
        parts.append(torch.stack([ex.detach(), eq.detach()]))
    return total, torch.stack(parts)


def training_settings(p: dict) -> dict:
    """The `posenet` training keys of `p` with the schema's defaults for those it leaves out (the keys that do not
    change training are left out, so that model.pt's meta lists what trained the model)."""
    full = slschema.complete(p, "posenet")
    return {k: v for k, v in full.items() if k not in NON_TRAINING_KEYS}


def lr_at(epoch: float, p: dict) -> float:
    """Learning rate at a (fractional) epoch: `step` (lr x gamma^floor(epoch / step_epochs), Caffe's step policy),
    `cosine` (to zero over the run) or `constant`."""
    base = float(p["lr"])
    kind = p["lr_schedule"]
    if kind == "step":
        return base * float(p["lr_gamma"]) ** math.floor(epoch / float(p["lr_step_epochs"]))
    if kind == "cosine":
        return base * 0.5 * (1.0 + math.cos(math.pi * min(1.0, epoch / max(float(p["epochs"]), 1e-9))))
    if kind == "constant":
        return base
    raise SynthlocError(f"config key posenet.lr_schedule: unknown schedule {kind!r}")


def make_optimizer(model: torch.nn.Module, p: dict) -> torch.optim.Optimizer:
    name = p["optimizer"]
    if name == "sgd":
        return torch.optim.SGD(
            model.parameters(),
            lr=float(p["lr"]),
            momentum=float(p["momentum"]),
            weight_decay=float(p["weight_decay"]),
        )
    if name == "adam":
        return torch.optim.Adam(model.parameters(), lr=float(p["lr"]), weight_decay=float(p["weight_decay"]))
    raise SynthlocError(f"config key posenet.optimizer: unknown optimiser {name!r} (sgd or adam)")


def chordal_mean_quat(q: np.ndarray) -> np.ndarray:
    """The chordal L2 mean rotation of unit quaternions (..., 4): projection of the mean rotation matrix onto SO(3)."""
    from ..geometry import quat_to_rot, rot_to_quat

    M = quat_to_rot(q).mean(axis=0)
    U, _, Vt = np.linalg.svd(M)
    R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    return rot_to_quat(R)


def build_model(kind: str, p: dict) -> PoseNet:
    return PoseNet(
        in_channels=data.channels(kind),
        input_size=int(p["crop"]),
        width=float(p["width"]),
        lrn=bool(p["lrn"]),
        dropout_aux=float(p["dropout_aux"]),
        dropout_final=float(p["dropout_final"]),
    )


def training_policy(p: dict, device) -> slprecision.Policy:
    """The precision policy of the `posenet` settings `p` on `device` (`synthloc.precision.resolve`)."""
    return slprecision.resolve("posenet", p["precision"], p["channels_last"], device, amp=bool(p["amp"]))


def inference_policy(meta: dict, device) -> slprecision.Policy:
    """The policy a trained model predicts with on `device`: its configured precision and format (model.pt's
    `params`) resolved there, so `auto` follows the inference machine; a model from before the policy: fp32."""
    params = meta.get("params", {})
    return slprecision.from_settings("posenet", params, device, amp=bool(params.get("amp", True)))


def precision_record(meta: dict, device) -> dict:
    """{"training": the policy a model trained with, "inference": the one it predicts with on `device`}, as
    labels ("bf16 + channels-last"), for metrics.json; a model from before the policy trained in fp32."""
    params = meta.get("params", {})
    trained = meta.get("precision") or {"label": "fp32" + (" + channels-last" if params.get("channels_last") else "")}
    return {"training": trained["label"], "inference": inference_policy(meta, device).label()}


def iterations_for(n_frames: int, p: dict) -> tuple[int, int]:
    """(batch size, iterations) for `epochs` passes over n frames (batches are full; at least one step)."""
    b = min(int(p["batch_size"]), n_frames)
    per_epoch = max(1, n_frames // b)
    return b, max(1, int(round(float(p["epochs"]) * per_epoch)))


def train(
    kind: str,
    frames_npy: str | Path,
    table_tsv: str | Path,
    model_out: str | Path,
    log_out: str | Path,
    p: dict,
    seed: int,
    scene: str,
    device: str = "auto",
    init_weights: str | None = None,
    threads: int = 1,
    allow_pickle: bool = False,
    timing_out: str | Path | None = None,
) -> dict:
    """Train PoseNet on one input's encoded training split; write `model.pt`, `train_log.csv` and the timings
    (`timing_out`, default train_timing.json beside `model_out`); return meta.

    `p` holds the `posenet` keys that change training (`Plan.posenet_train_settings`); keys it leaves out take
    the schema's defaults. allow_pickle: unpickle fully an `init_weights` file the safe reader refuses (config
    posenet.allow_pickle; unsafe, it runs code from the file)."""
    p = training_settings(p)
    dev = resolve_device(device)
    frames = data.load_frames(frames_npy, kind)
    table = data.read_table(table_tsv)
    if len(table) != len(frames):
        raise SynthlocError(f"{frames_npy}: {len(frames)} frames but {table_tsv} lists {len(table)}")
    y = data.targets(table)
    run_seed = stable_seed(seed, "posenet", scene)  # not the input: every input gets the same schedule
    torch.manual_seed(run_seed)
    if dev.type == "cpu":
        torch.use_deterministic_algorithms(True, warn_only=True)
    else:
        torch.backends.cudnn.benchmark = True
    model = build_model(kind, p)
    init = None
    if init_weights:
        init = load_googlenet_weights(model, init_weights, allow_pickle=allow_pickle)
    if p["init_pose_bias"]:
        model.init_pose_bias(y[:, :3].mean(axis=0), chordal_mean_quat(y[:, 3:]))
    norm = data.normalisation(frames, p["input_norm"])
    policy = training_policy(p, dev)
    cl = policy.channels_last
    model = model.to(dev, memory_format=torch.channels_last if cl else torch.contiguous_format)
    opt = make_optimizer(model, p)
    batch, iters = iterations_for(len(frames), p)
    per_epoch = max(1, len(frames) // batch)
    batches = data.Batches(frames, y, batch, int(p["crop"]), iters, seed=stable_seed(run_seed, "batches"))
    weights = tuple(float(v) for v in p["head_weights"])
    beta = float(p["beta"])
    use_amp = policy.precision != "fp32"
    scaler = torch.amp.GradScaler("cuda", enabled=policy.grad_scaler)
    rows, elapsed, t_data, t0 = [], [], 0.0, time.perf_counter()
    model.train()
    log_every = max(1, per_epoch)
    it = 0
    t_wait = time.perf_counter()
    with interrupt.stoppable():
        for it, (xb, yb) in enumerate(progress(batches, total=iters, desc=f"train {kind}"), start=1):
            t_data += time.perf_counter() - t_wait
            epoch = (it - 1) / per_epoch
            for g in opt.param_groups:
                g["lr"] = lr_at(epoch, p)
            x = data.to_input(xb, norm, dev, cl)
            yb = yb.to(dev, non_blocking=True)
            with policy.autocast():
                heads = model(x)
            loss, parts = posenet_loss(heads, yb[:, :3], yb[:, 3:], beta, weights)
            opt.zero_grad(set_to_none=True)
            scaler.scale(loss).backward()
            scaler.step(opt)
            scaler.update()
            if it % log_every == 0 or it == iters:  # the only host syncs of the loop
                value = loss.item()
                if not math.isfinite(value):
                    raise SynthlocError(
                        f"PoseNet ({kind}): the loss became {value} at iteration {it}; lower posenet.lr (now {p['lr']})"
                    )
                ex, eq = parts[-1].tolist()
                rows.append((it, it / per_epoch, opt.param_groups[0]["lr"], value, ex, eq))
                elapsed.append(time.perf_counter() - t0)
            t_wait = time.perf_counter()
            if interrupt.requested():
                raise interrupt.stop(
                    f"PoseNet {kind}", f"iteration {it} of {iters}; no checkpoint: run again to train it from the start"
                )
    if dev.type == "cuda":
        torch.cuda.synchronize()
    train_s = time.perf_counter() - t0
    meta = {
        "input": kind,
        "scene": scene,
        "net": model.config,
        "norm": norm,
        "n_train": int(len(frames)),
        "frame_size": [int(frames.shape[2]), int(frames.shape[1])],
        "batch_size": batch,
        "iterations": iters,
        "epochs": iters / per_epoch,
        "device": str(dev),
        "threads": int(threads),
        "amp": use_amp,
        "precision": policy.meta(),
        "seed": run_seed,
        "init_weights": init_weights,
        "init": init,
        "final_loss": rows[-1][3] if rows else None,
        "params": {k: v for k, v in p.items()},
    }
    timing = {
        "input": kind,
        "scene": scene,
        "device": str(dev),
        "threads": int(threads),
        "precision": policy.label(),
        "precision_reason": policy.reason,
        "iterations": iters,
        "batch_size": batch,
        "train_s": train_s,
        "data_wait_s": t_data,
        "images_per_s": iters * batch / max(train_s, 1e-9),
        "log": [{"iteration": r[0], "elapsed_s": round(e, 3)} for r, e in zip(rows, elapsed)],
    }
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    atomic_torch_save({"state_dict": state, "meta": meta}, model_out)
    with atomic_write(log_out, "w") as fh:
        fh.write(LOG_HEADER + "\n")
        for r in rows:
            fh.write(f"{r[0]},{r[1]:.4f},{r[2]:.6g},{r[3]:.6g},{r[4]:.6g},{r[5]:.6g}\n")
    atomic_json(timing, Path(model_out).with_name(TRAIN_TIMING) if timing_out is None else timing_out)
    log.info(
        "PoseNet %s: %d iterations (%.1f epochs) of %d in %.1f s (%.1f images/s, data wait %.1f %%, %s), "
        "final loss %.4g",
        kind,
        iters,
        meta["epochs"],
        batch,
        train_s,
        timing["images_per_s"],
        100 * t_data / max(train_s, 1e-9),
        policy.label(),
        meta["final_loss"] or float("nan"),
    )
    return meta


def load_model(path: str | Path, device: torch.device) -> tuple[PoseNet, dict]:
    """A trained PoseNet (eval mode, on `device`) and its meta from `model.pt`."""
    path = Path(path)
    ck = load_torch_file(path, "synthloc PoseNet model")  # runs no code from the file; one-line errors
    try:
        meta = ck["meta"]
        model = PoseNet(**meta["net"])
        model.load_state_dict(ck["state_dict"])
    except (KeyError, RuntimeError, TypeError, ValueError, IndexError) as e:
        first = (str(e).strip().splitlines() or [""])[0][:300]
        raise SynthlocError(f"{path}: not a synthloc PoseNet model ({type(e).__name__}: {first})") from None
    model = model.to(device, memory_format=inference_policy(meta, device).memory_format).eval()
    return model, meta


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule train_posenet: PoseNet on input `conf["input"]` of room `conf["scene"]` from the encoded training
    `frames` and `table` (optional initial `weights`): model.pt, its log and timing."""
    weights = inputs.weights[0] if len(inputs.weights) else None
    train(
        conf["input"],
        inputs.frames,
        inputs.table,
        outputs.model,
        outputs.log,
        dict(conf["posenet"]),
        seed=int(conf["seed"]),
        scene=conf["scene"],
        device=conf["device"],
        init_weights=weights,
        threads=threads,
        allow_pickle=bool(conf["allow_pickle"]),
        timing_out=outputs.timing,
    )
