"""PoseNet trained on the scan's own renders (issue 23, part 3): the PoseNet-alone baseline a sceptic asks for,
and its pose as one more coarse candidate of the chain.

Training frames (`training_frames`): the real mapping frames and `posenet.views_per_frame` synthetic views around
each mapping pose, drawn as the database views are (`views.view_poses`: the same perturbation and free-space test,
their own seed), rendered from the fused mesh with the mapping camera at every `posenet.stride`-th pixel (PoseNet
sees frames of about 85 x 64 px, so the full resolution buys nothing) and, with `posenet.noise`, through the
Kinect noise model at the sensor's resolution. Each frame is encoded as PoseNet's depth input (`posenet.input`,
`encodings.encode_depth`) at `posenet.train.resize`, and GoogLeNet-PoseNet is trained from scratch with the
`posenet.train` settings (the keys of the `posenet` block, `synthloc.posenet.training.train`) on the poses in
the scan's own world frame, once per scan on the whole map.

At query time (`ScanPoseNet.predict`) each query's depth gives one pose. Alone and unrefined it is the baseline
`posenet` (its confidence: the share of the query's points within `inlier_distance` of the mesh at that pose, the
chain's measure without ICP). As a candidate (`refine_candidate`) it is turned by `candidate_yaws` like a
retrieved pose, ranked by rendered-depth agreement, the `refine_top` best refined by ICP, and the better fit of
that and the chain's own answer is kept by the chain's rule (`candidates.best_fit`): the alternative
`with_posenet`, reported against the chain paired per query (PoseNet is not among the chain's own candidates by
default: the mapping frames did not choose it, and the threshold's folds would each need a PoseNet of their own).
"""

from __future__ import annotations

import logging
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..geometry import Intrinsics, poses_from_tum, poses_to_tum
from ..utils import SynthlocError, stable_seed

log = logging.getLogger(__name__)


def training_frames(scan_map, mseq, mdepth, block: dict) -> tuple[list[np.ndarray], np.ndarray, Intrinsics, int]:
    """(depth frames, camera-to-world poses (n, 4, 4), their camera, synthetic views dropped): the real mapping
    frames (subsampled to the views' camera) and the rendered views around their poses."""
    from ..schema import complete
    from .views import ViewSettings, render_views, view_poses

    block = complete(block, "scan")
    pn = block["posenet"]
    st = replace(
        ViewSettings.from_block(block),
        per_frame=int(pn["views_per_frame"]),
        stride=int(pn["stride"]),
        noise=bool(pn["noise"]),
        seed=stable_seed(int(block["seed"]), "scan", "posenet"),
    )
    P, _, dropped = view_poses(mseq.poses, scan_map.stats["free_space"], st)
    views = render_views(scan_map.vertices, scan_map.faces, mseq.intrinsics, P, st)
    s = int(pn["stride"])
    real = [np.asarray(d, np.float32)[::s, ::s] for d in mdepth]
    return real + list(views), np.concatenate([mseq.poses, P]), mseq.intrinsics.strided(s), int(dropped)


def encode(depths, K: Intrinsics, kind: str, size) -> np.ndarray:
    """uint8 (n, h, w, C) PoseNet inputs of depth frames seen with camera K, resized to size = (width, height)."""
    from ..posenet.data import encode_image

    return np.stack([encode_image(d, kind, K, size) for d in depths])


@dataclass
class ScanPoseNet:
    """A PoseNet trained on one scan's renders: the model, its meta, the query camera's encoding and timings."""

    model: object
    meta: dict
    kind: str
    stride: int
    timing: dict

    @classmethod
    def train(cls, scan_map, mseq, mdepth, block: dict, threads: int = 1) -> ScanPoseNet:
        """Render and encode the training frames, train PoseNet (in a scratch folder), load it for inference."""
        import pandas as pd
        import torch

        from ..posenet.data import POSE_COLUMNS, continuous_quat
        from ..posenet.training import load_model, train
        from ..schema import complete

        block = complete(block, "scan")
        pn = block["posenet"]
        try:
            p = complete(dict(pn["train"]), "posenet")
        except SynthlocError as e:  # the keys sit under scan.posenet.train here
            raise SynthlocError(str(e).replace("config key posenet.", "config key scan.posenet.train.")) from None
        t0 = time.perf_counter()
        depths, poses, K, dropped = training_frames(scan_map, mseq, mdepth, block)
        frames = encode(depths, K, pn["input"], p["resize"])
        t1 = time.perf_counter()
        rows = poses_to_tum(poses)
        rows[:, 3:] = continuous_quat(rows[:, 3:])
        table = pd.DataFrame(rows, columns=POSE_COLUMNS)
        table.insert(0, "stamp", np.arange(len(table), dtype=np.float64))
        table.insert(0, "timestamp", np.arange(len(table), dtype=np.float64))
        table.insert(0, "frame", np.arange(len(table)))
        table.insert(0, "folder", "scan")
        with tempfile.TemporaryDirectory(prefix="synthloc-scan-posenet-") as tmp:
            tmp = Path(tmp)
            np.save(tmp / "frames.npy", frames)
            table.to_csv(tmp / "table.tsv", sep="\t", index=False, float_format="%.9f")
            train(
                pn["input"],
                tmp / "frames.npy",
                tmp / "table.tsv",
                tmp / "model.pt",
                tmp / "train_log.csv",
                p,
                int(block["seed"]),
                "scan",
                device="cpu",
                threads=threads,
            )
            model, meta = load_model(tmp / "model.pt", torch.device("cpu"))
        timing = {"render_encode_s": t1 - t0, "train_s": time.perf_counter() - t1}
        log.info(
            "scan PoseNet (%s): %d training frames (%d real, %d views; %d draws dropped), render + encode %.1f s, "
            "train %.1f s",
            pn["input"],
            len(frames),
            len(mdepth),
            len(frames) - len(mdepth),
            dropped,
            timing["render_encode_s"],
            timing["train_s"],
        )
        meta = {**meta, "n_real": len(mdepth), "n_views": len(frames) - len(mdepth), "views_dropped": dropped}
        return cls(model, meta, pn["input"], int(pn["stride"]), timing)

    def predict(self, depths, K: Intrinsics) -> np.ndarray:
        """Camera-to-world poses (n, 4, 4) PoseNet predicts for query depth frames seen with camera K."""
        import torch

        from ..posenet.evaluation import predict

        s = self.stride
        small = [np.asarray(d, np.float32)[::s, ::s] for d in depths]
        frames = encode(small, K.strided(s), self.kind, self.meta["frame_size"])
        with torch.no_grad():
            return poses_from_tum(predict(self.model, self.meta, frames, torch.device("cpu")))


def alone(scan_map, depth: np.ndarray, K: Intrinsics, T_wc: np.ndarray):
    """The PoseNet-alone baseline for one query: its pose unrefined, with the chain's fit measures there."""
    from .refine import Refined, fit_quality, query_points

    pts = query_points(depth, K, scan_map.target.settings)
    frac, rms = fit_quality(scan_map.target, pts, T_wc)
    return Refined(np.asarray(T_wc, np.float64), frac, rms, 0, False, len(pts))


def refine_candidate(scan_map, depth: np.ndarray, K: Intrinsics, T_wc: np.ndarray, chain, block: dict):
    """`with_posenet` for one query: PoseNet's pose turned by `candidate_yaws`, ranked and refined as the chain's
    candidates are (`candidates.relocalise`), against the chain's own answer `chain` (a Relocalisation); the
    better fit by the chain's rule."""
    from .candidates import best_fit, relocalise, turned

    mine = relocalise(scan_map, depth, K, turned(np.asarray(T_wc)[None], block["candidate_yaws"]), block)
    return [chain.fit, mine.fit][best_fit([chain.fit, mine.fit])]
