"""PoseNet data: which frames, their encoded images (once per input, memory-mapped) and batches with crops.

A split (the training split or a test set) is a list of TUM folders. `frame_table` picks its frames (all, or an
evenly spaced subset when capped) and their poses, with timestamps made unique and increasing across folders (so
that one TUM file can hold a split made of several trajectories). Quaternions are not forced to qw >= 0 (which
flips their sign wherever a trajectory crosses qw = 0): the loss is blind to the sign (`training.quat_loss`), and
the table keeps each folder's quaternions sign-continuous (`continuous_quat`), so the file shows no seam either.
`encode_split` encodes every frame once, resizes it (aspect not kept, area interpolation; the paper: 341 x 256)
and stores a uint8 (N, H, W, C) `.npy` that training memory-maps. `Batches` draws seeded batches with random
(training) or centre (test) square crops, gathered with one vectorised index per batch in a background thread.
`encode` (re-exported as `synthloc.posenet.encode`) is the encoding stage's entry: table, frames, table file.
"""

from __future__ import annotations

import logging
import queue
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from ..contracts.posenet import INPUTS
from ..geometry import poses_to_tum
from ..utils import SynthlocError, atomic_path, atomic_write, progress

log = logging.getLogger("synthloc.posenet")

POSE_COLUMNS = ["tx", "ty", "tz", "qx", "qy", "qz", "qw"]
CAFFE_MEAN_RGB = (123.0, 117.0, 104.0)  # ImageNet mean of Caffe's GoogLeNet, in RGB order (Caffe feeds BGR)


def channels(kind: str) -> int:
    """Input channels of an input kind: 1 for the single-channel depth image, else 3."""
    if kind not in INPUTS:
        raise SynthlocError(f"config key posenet.inputs: unknown input {kind!r}; expected one of {INPUTS}")
    return 1 if kind == "single" else 3


def select(n: int, cap: int | None) -> np.ndarray:
    """Indices of at most `cap` of n frames, evenly spaced over the sequence (all when cap is None or >= n)."""
    if cap is None or cap >= n:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, int(cap))).astype(int))


def unique_stamps(stamps: list[np.ndarray], gap: float = 1.0) -> list[np.ndarray]:
    """Shift each folder's timestamps so that they follow the previous folder's (unchanged when already later)."""
    out, last = [], -np.inf
    for t in stamps:
        t = np.asarray(t, dtype=np.float64)
        shift = max(0.0, last + gap - t[0]) if len(t) else 0.0
        out.append(t + shift)
        last = out[-1][-1] if len(t) else last
    return out


def continuous_quat(q: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) with signs chosen so that each agrees with the previous one (<q_i, q_i-1> >= 0) and the
    first has qw >= 0: the same rotations, without the sign flips a qw >= 0 convention puts where qw crosses 0."""
    q = np.asarray(q, dtype=np.float64)
    if len(q) == 0:
        return q.copy()
    step = np.sign(np.einsum("ij,ij->i", q[1:], q[:-1]))
    step[step == 0] = 1.0
    first = -1.0 if q[0, 3] < 0 else 1.0
    return q * (first * np.cumprod(np.r_[1.0, step]))[:, None]


def to_world(T: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Camera-to-world poses (N, 4, 4) of a mesh file's frame taken into the scene's frame by its mesh_to_world M
    (scale and up axis): positions scaled and turned, rotations turned (the scale taken out), as trajectory.files."""
    M = np.asarray(M, dtype=np.float64)
    scale = float(np.cbrt(np.linalg.det(M[:3, :3])))
    out = np.array(T, dtype=np.float64, copy=True)
    out[:, :3, :3] = (M[:3, :3] / scale) @ out[:, :3, :3]
    out[:, :3, 3] = out[:, :3, 3] @ M[:3, :3].T + M[:3, 3]
    return out


def mesh_to_world(scene_yaml: str | Path) -> np.ndarray:
    """The 4 x 4 mesh_to_world of a scene.yaml (identity for a procedural room)."""
    from ..utils import read_yaml

    meta = read_yaml(scene_yaml, "scene file")
    M = np.asarray((meta or {}).get("mesh_to_world", np.eye(4)), dtype=np.float64)
    if M.shape != (4, 4) or not np.isfinite(M).all():
        raise SynthlocError(f"{scene_yaml}: mesh_to_world is not a finite 4 x 4 matrix")
    return M


def frame_table(folders: list[str], cap: int | None = None, world: np.ndarray | None = None) -> pd.DataFrame:
    """The frames of a split: folder, frame (index in `read_sequence` order), timestamp, stamp (unique), pose.

    `cap` limits the split to that many frames in all, spread over the folders in proportion to their length;
    `world` (a mesh_to_world matrix) takes poses given in a mesh file's frame (real frames) into the scene's.
    """
    from ..io.tum_folder import read_sequence

    if not folders:
        raise SynthlocError("PoseNet: a split without sequences (check roles posenet_train / posenet_test)")
    seqs = [read_sequence(f) for f in folders]
    total = sum(len(s) for s in seqs)
    if total == 0:
        raise SynthlocError(f"PoseNet: no frames in {', '.join(map(str, folders))}")
    parts = []
    for f, s in zip(folders, seqs):
        k = None if cap is None else max(1, int(round(cap * len(s) / total)))
        idx = select(len(s), k)
        rows = poses_to_tum(s.poses[idx] if world is None else to_world(s.poses[idx], world))
        rows[:, 3:] = continuous_quat(rows[:, 3:])
        df = pd.DataFrame(rows, columns=POSE_COLUMNS)
        df.insert(0, "timestamp", s.timestamps[idx])
        df.insert(0, "frame", idx)
        df.insert(0, "folder", str(f))
        parts.append(df)
    stamps = unique_stamps([p["timestamp"].to_numpy() for p in parts])
    for p, t in zip(parts, stamps):
        p.insert(3, "stamp", t)
    return pd.concat(parts, ignore_index=True)


def write_table(path: str | Path, table: pd.DataFrame) -> None:
    with atomic_write(path, "w") as fh:
        table.to_csv(fh, sep="\t", index=False, float_format="%.9f")


def read_table(path: str | Path) -> pd.DataFrame:
    path = Path(path)
    try:
        t = pd.read_csv(path, sep="\t")
    except (OSError, ValueError) as e:
        raise SynthlocError(f"{path}: cannot read the PoseNet frame table ({e})") from None
    need = ["folder", "frame", "timestamp", "stamp", *POSE_COLUMNS]
    missing = [c for c in need if c not in t.columns]
    if missing:
        raise SynthlocError(f"{path}: frame table lacks columns {missing}")
    return t


def targets(table: pd.DataFrame) -> np.ndarray:
    """(N, 7) float32 regression targets: position and quaternion (scalar last; its sign as the table keeps it,
    which the sign-invariant loss ignores)."""
    return table[POSE_COLUMNS].to_numpy(dtype=np.float32)


def encode_frame(seq, i: int, kind: str, size: tuple[int, int]) -> np.ndarray:
    """Frame i of `seq` in input `kind`, resized to size = (width, height): uint8 (h, w, C)."""
    return encode_image(seq.rgb(i) if kind == "rgb" else seq.depth(i), kind, seq.intrinsics, size)


def encode_image(img: np.ndarray, kind: str, K, size: tuple[int, int]) -> np.ndarray:
    """A colour image (`rgb`) or a depth image (m) seen with camera K in input `kind`, resized to size = (width,
    height) with area interpolation: uint8 (h, w, C)."""
    import cv2

    from ..encodings import encode_depth

    img = img if kind == "rgb" else encode_depth(img, kind, K)
    img = cv2.resize(img, tuple(int(v) for v in size), interpolation=cv2.INTER_AREA)
    return img[..., None] if img.ndim == 2 else img


def encode_split(table: pd.DataFrame, kind: str, size: tuple[int, int], out_npy: str | Path, threads: int = 1) -> None:
    """Encode the frames of `table` once into a uint8 (N, h, w, C) `.npy` (written atomically, memory-mapped)."""
    from ..io.tum_folder import read_sequence

    seqs = {f: read_sequence(f) for f in table["folder"].unique()}
    n, c = len(table), channels(kind)
    w, h = int(size[0]), int(size[1])
    jobs = list(zip(table["folder"], table["frame"].astype(int)))
    with atomic_path(out_npy) as tmp:
        arr = np.lib.format.open_memmap(tmp, mode="w+", dtype=np.uint8, shape=(n, h, w, c))

        def one(k: int) -> None:
            f, i = jobs[k]
            arr[k] = encode_frame(seqs[f], i, kind, (w, h))  # noqa: F821  (bound above; ruff reads the `del` below)

        with ThreadPoolExecutor(max(1, threads)) as pool:
            for _ in progress(pool.map(one, range(n)), total=n, desc=f"encode {kind}"):
                pass
        arr.flush()
        del arr
    log.info("encoded %d frames as %s at %dx%d -> %s", n, kind, w, h, out_npy)


def encode(
    folders: list[str],
    kind: str,
    size,
    cap: int | None,
    out_npy: str | Path,
    out_tsv: str | Path,
    threads: int = 1,
    world_yaml: str | Path | None = None,
) -> None:
    """Pick a split's frames (evenly capped at `cap`), write their table (poses, stamps) and encoded frames.

    world_yaml: the scene.yaml whose mesh_to_world takes the folders' poses into the room's frame (a test set of
    real frames posed in the mesh file's frame); None: the poses are the room's already (renders)."""
    world = None if world_yaml is None else mesh_to_world(world_yaml)
    table = frame_table(list(folders), cap, world)
    encode_split(table, kind, tuple(size), out_npy, threads)
    write_table(out_tsv, table)


def load_frames(path: str | Path, kind: str | None = None) -> np.ndarray:
    """The memory-mapped uint8 (N, H, W, C) array of an encoded split."""
    path = Path(path)
    try:
        arr = np.load(path, mmap_mode="r")
    except (OSError, ValueError) as e:
        raise SynthlocError(f"{path}: cannot read encoded PoseNet frames ({e})") from None
    if arr.dtype != np.uint8 or arr.ndim != 4 or (kind is not None and arr.shape[3] != channels(kind)):
        raise SynthlocError(
            f"{path}: expected uint8 (N, H, W, {channels(kind) if kind else 'C'}) frames, got {arr.dtype} {arr.shape}"
        )
    return arr


# -- normalisation -------------------------------------------------------------------------------------------------
def normalisation(frames: np.ndarray, mode: str, max_frames: int = 512) -> dict:
    """Per-channel input normalisation: x_net = (x[..., order] - mean) / std, with x in 0..255.

    `dataset`: mean and std of the training frames (channels as stored; for training from scratch).
    `caffe`: Caffe GoogLeNet's convention, for `init_weights`: BGR channel order, ImageNet mean, no scaling.
    """
    c = frames.shape[3]
    if mode == "caffe":
        mean_rgb = np.array(CAFFE_MEAN_RGB)
        if c == 1:
            return {"order": [0], "mean": [float(mean_rgb.mean())], "std": [1.0]}
        return {"order": [2, 1, 0], "mean": mean_rgb[::-1].tolist(), "std": [1.0, 1.0, 1.0]}
    if mode != "dataset":
        raise SynthlocError(f"config key posenet.input_norm: expected dataset or caffe, got {mode!r}")
    idx = select(len(frames), max_frames)
    sample = np.asarray(frames[idx], dtype=np.float64).reshape(-1, c)
    std = np.maximum(sample.std(axis=0), 1.0)
    return {"order": list(range(c)), "mean": sample.mean(axis=0).tolist(), "std": std.tolist()}


def to_input(x_u8, norm: dict, device, channels_last: bool = True):
    """uint8 (B, h, w, C) batch (numpy or torch) -> normalised float32 NCHW tensor on `device`."""
    import torch

    x = torch.as_tensor(x_u8).to(device, non_blocking=True)
    order = norm["order"]
    if order != list(range(x.shape[-1])):
        x = x[..., order]
    mean = torch.tensor(norm["mean"], dtype=torch.float32, device=device)
    std = torch.tensor(norm["std"], dtype=torch.float32, device=device)
    x = ((x.float() - mean) / std).permute(0, 3, 1, 2)  # an NHWC buffer seen as NCHW: channels_last strides
    return x if channels_last else x.contiguous()


# -- crops and batches --------------------------------------------------------------------------------------------
def crop_batch(frames: np.ndarray, idx: np.ndarray, oy: np.ndarray, ox: np.ndarray, crop: int) -> np.ndarray:
    """frames[idx] cropped to crop x crop at per-sample offsets (oy, ox): one vectorised gather, (B, c, c, C)."""
    ar = np.arange(crop)
    block = np.asarray(frames[np.asarray(idx)])  # reads only these frames from a memory map
    b = np.arange(len(idx))[:, None, None]
    return block[b, (oy[:, None] + ar)[:, :, None], (ox[:, None] + ar)[:, None, :]]


def centre_offsets(shape: tuple[int, int], crop: int) -> tuple[int, int]:
    h, w = shape
    if crop > min(h, w):
        raise SynthlocError(f"config key posenet.crop: {crop} px is larger than the resized frames ({w}x{h})")
    return (h - crop) // 2, (w - crop) // 2


class Batches:
    """Seeded training batches: each epoch a permutation of the frames, random crops; prefetched in a thread.

    The sequence of (indices, offsets) depends only on `seed`, so every input and every device sees the same
    schedule. Iterating yields (uint8 (B, c, c, C) numpy batch, (B, 7) float32 targets) for `iterations` steps.
    """

    def __init__(
        self,
        frames: np.ndarray,
        y: np.ndarray,
        batch_size: int,
        crop: int,
        iterations: int,
        seed: int,
        random_crop: bool = True,
        prefetch: int = 3,
    ):
        import torch

        self.frames, self.y = frames, y
        self.batch_size = min(int(batch_size), len(frames))
        self.crop, self.iterations, self.prefetch = int(crop), int(iterations), prefetch
        self.random_crop = random_crop
        self.rng = np.random.default_rng(seed)
        centre_offsets(frames.shape[1:3], crop)
        self.pin = torch.cuda.is_available()

    def plan(self):
        """(indices, oy, ox) per step, drawn epoch by epoch (drop-last, so every batch is full)."""
        n, b = len(self.frames), self.batch_size
        h, w = self.frames.shape[1:3]
        done = 0
        while done < self.iterations:
            perm = self.rng.permutation(n)
            for s in range(0, n - b + 1, b):
                if done >= self.iterations:
                    return
                idx = perm[s : s + b]
                if self.random_crop:
                    oy = self.rng.integers(0, h - self.crop + 1, size=b)
                    ox = self.rng.integers(0, w - self.crop + 1, size=b)
                else:
                    cy, cx = centre_offsets((h, w), self.crop)
                    oy, ox = np.full(b, cy), np.full(b, cx)
                done += 1
                yield idx, oy, ox

    def _make(self, idx, oy, ox):
        import torch

        x = torch.from_numpy(crop_batch(self.frames, idx, oy, ox, self.crop))
        y = torch.from_numpy(self.y[idx])
        if self.pin:
            x, y = x.pin_memory(), y.pin_memory()
        return x, y

    def __len__(self) -> int:
        return self.iterations

    def __iter__(self):
        q: queue.Queue = queue.Queue(maxsize=self.prefetch)
        stop = threading.Event()
        sentinel = object()

        def worker():
            try:
                for step in self.plan():
                    if stop.is_set():
                        return
                    q.put(self._make(*step))
                q.put(sentinel)
            except BaseException as e:  # noqa: BLE001 - re-raised in the consumer
                q.put(e)

        t = threading.Thread(target=worker, daemon=True)
        t.start()
        try:
            while True:
                item = q.get()
                if item is sentinel:
                    return
                if isinstance(item, BaseException):
                    raise item
                yield item
        finally:
            stop.set()
            while not q.empty():
                q.get_nowait()


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule encode_posenet: one split's frames (`seqs`) as PoseNet input `conf["input"]` (`frames`, `table`)."""
    world = [inputs.world] if isinstance(inputs.world, str) else list(inputs.world)
    encode(
        list(inputs.seqs),
        conf["input"],
        conf["size"],
        conf["cap"],
        outputs.frames,
        outputs.table,
        threads=threads,
        world_yaml=world[0] if world else None,
    )
