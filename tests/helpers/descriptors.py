"""A tiny Siamese branch for the descriptor tests: SIZE (the frames' side) and an untrained, seeded model.pt."""

from __future__ import annotations

import torch

from synthloc import siamese

SIZE = 48


def tiny_model(path, modality: str, seed: int):
    """An untrained (seeded) Siamese branch saved in the model.pt format."""
    args = siamese.arch_args(
        siamese.Settings.from_config(
            {"width": 0.125, "embedding_dim": 8, "lrn": True, "dropout": 0.5, "input_size": SIZE}
        )
    )
    torch.manual_seed(seed)
    branch = siamese.build_branch(args)
    siamese.init_weights(branch)
    siamese.save_model(
        path,
        branch,
        {"arch_args": args, "modality": modality, "input_size": SIZE, "iterations": 0, "final": {"val_auc": 0.5}},
    )
    return path
