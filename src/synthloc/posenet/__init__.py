"""PoseNet depth relocalisation (Li et al. 2016): the workflow's parallel branch.

One room (`posenet.scene`): training frames from the `posenet_train` trajectories rendered with lights on; test
sets (`posenet.test_sets`): the `posenet_test` trajectories rendered dim (the interpolation ring, inside the
training coverage), poses at least `posenet.extrapolation_min_m` from every training pose rendered dim
(`extrapolation`), or a TUM folder of real frames. Per input (single, triple, normals, jet depth images and the
dim-colour RGB baseline) the stage encodes each split once (`encode`), trains a GoogLeNet PoseNet
(`training.train`), predicts each test set (`evaluation.evaluate`); per test set `score.score_set` scores it
with the nearest-neighbour and mean-pose baselines (block-bootstrap intervals, `stats`), and one summary job per
room writes Table II, the error CDFs and the paper's Fig. 5 (`summary.summarise`, `figures`).

Submodules: `inputs` (the input kinds, test-set names), `data` (frames, encodings, crops, batches, and `encode`,
the encoding stage's entry), `training` (loss, solver, model file), `evaluation` (predictions, errors, baselines),
`extrapolation` (the extrapolation poses), `stats` (intervals), `summary` (Table II), `figures`. The network is
`synthloc.nets.googlenet`.

This module only re-exports: `INPUTS` directly, and `encode`, `train`, `evaluate`, `score_set`, `summarise` on
first use. No submodule imports the package back.
"""

from __future__ import annotations

from ..contracts.posenet import INPUTS

_LAZY = {
    "encode": "data",
    "train": "training",
    "evaluate": "evaluation",
    "score_set": "score",
    "summarise": "summary",
}


def __getattr__(name: str):
    """`encode`, `train`, `evaluate`, `score_set`, `summarise` load their submodules (pandas, torch) on first use:
    importing the package for `INPUTS` should not pay for torch."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["INPUTS", "encode", "train", "evaluate", "score_set", "summarise"]
