"""PoseNet depth relocalisation (Li et al. 2016): the workflow's parallel branch.

One room (`posenet.scene`): training frames from the `posenet_train` trajectories rendered with lights on, test
frames from the `posenet_test` trajectories rendered dim. Per input (single, triple, normals, jet depth images
and the dim-colour RGB baseline) the stage encodes each split once (`encode`), trains a GoogLeNet PoseNet
(`training.train`), predicts the test frames (`evaluation.evaluate`), and one summary job writes Table II with the
nearest-neighbour and mean-pose baselines, error CDFs and the paper's Fig. 5 (`evaluation.summarise`).

Submodules: `inputs` (the input kinds), `data` (frames, encodings, crops, batches, and
`encode`, the encoding stage's entry), `training` (loss, solver, model file), `evaluation` (predictions, errors,
baselines, table, figures). The network is `synthloc.nets.googlenet`.

This module only re-exports: `INPUTS` directly, and `encode`, `train`, `evaluate`, `summarise` on
first use. No submodule imports the package back.
"""

from __future__ import annotations

from .inputs import INPUTS

_LAZY = {"encode": "data", "train": "training", "evaluate": "evaluation", "summarise": "evaluation"}


def __getattr__(name: str):
    """`encode`, `train`, `evaluate`, `summarise` load their submodules (pandas, torch) on first use: importing
    the package for `INPUTS` should not pay for torch."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["INPUTS", "encode", "train", "evaluate", "summarise"]
