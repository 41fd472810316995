"""Siamese AlexNet trained with the contrastive loss on balanced overlap pairs (Sizikova et al. 2016, sec. 3.2).

One `AlexNet` module is applied to both images of every pair (so the two branches share weights by
construction), and the loss is Hadsell et al.'s contrastive loss on the Euclidean distance of the embeddings:
``L = 1/(2N) sum [ y d^2 + (1 - y) max(0, m - d)^2 ]``, y = 1 for a positive pair. SGD with momentum, from
scratch (He-normal initialisation: the paper's Caffe solver settings are not given). Departures the study
chooses between (config/study_training.yaml): `siamese.backbone: efficientnet_lite0` with `siamese.init: random |
imagenet` (`effnet_branch`), and `siamese.loss: triplet | multi_similarity` (`losses`: ranking losses mined in
the batch over its known labels).

Reproducibility and restarts:
- the batch of iteration t is a function of (seed, t) only (`IterationBatches`), dropout is reseeded from
  (seed, t) every step and augmentation is drawn from (seed, t); so training is a pure function of the
  configuration, and resuming from the checkpoint of iteration k gives the same weights as never stopping
  (on the CPU, with the same threads and versions; on a GPU up to cuDNN's nondeterminism). model.pt,
  train_log.csv and loss.png hold no wall-clock time (that is in timing.json), so they repeat byte for byte.
- checkpoints (`ckpt/iter_NNNNNNN.pt`, not a declared output) are written atomically and carry a SHA-256 of
  their payload: a damaged file is refused with a clear error, never half-loaded. A checkpoint from another
  configuration (different fingerprint) is discarded and training starts over.

Input normalisation: uint8 frames (HHA or RGB) become float (x - 128) / 64, i.e. roughly [-2, 2]; missing HHA
pixels (0) map to -2. Frames travel uint8 from the memory map to the device and are normalised there.

The code is split by concern, each submodule importing only those before it in this list:
- `settings`: the `siamese` config block as a typed `Settings` (schema defaults), and `net_config`;
- `model`: the branch (architecture arguments, initialisation, the pair forward pass), `normalise`, the
  contrastive loss; `effnet_branch`: the EfficientNet-Lite0 branch (`siamese.backbone`, `siamese.init`);
- `losses`: the ranking losses (triplet, multi-similarity) and the batch's known labels they mine over;
- `data`: the seeded batch of every iteration and the DataLoader over the pair shards;
- `validation`: pair distances, the best-accuracy threshold, ROC-AUC, the `Evaluator` of train_log.csv's rows;
- `checkpoint`: the self-verifying checkpoint files and the configuration fingerprint;
- `outputs`: model.pt (`save_model` / `load_model`), train_log.csv, loss.png, the timings' side file
  timing.json (`write_timing`) and init.pt (model.pt's format: the seeded initial weights, `INIT_FILE`);
- `trainer`: the training loop (`Trainer`), its learning-rate schedule and the seeded initial branch
  (`initial_branch`);
- `stage`: the workflow's entry, `train`.
Everything the workflow, descriptors, bench and tests use is re-exported here as `synthloc.siamese.<name>`, and no
submodule imports this package back. torch is imported inside the functions, so importing the package (the
Snakefile reads `MODALITY_OF_NET` and `net_config`) does not load it.
"""

from __future__ import annotations

from .checkpoint import CKPT_MAGIC, checkpoints, fingerprint, load_checkpoint, pairs_digest, save_checkpoint
from .data import IterationBatches, make_loader
from .losses import BatchLabels, mine_triplets, multi_similarity_loss, ranking_loss, triplet_loss
from .model import (
    MODALITY_OF_NET,
    NORM_MEAN,
    NORM_SCALE,
    arch_args,
    build_branch,
    contrastive_loss,
    contrastive_loss_from_distances,
    embedding_metric,
    init_weights,
    normalise,
    pair_forward,
)
from .outputs import (
    INIT_FILE,
    LOG_COLUMNS,
    MODEL_FORMAT,
    TIMING_FILE,
    load_model,
    plot_loss,
    save_model,
    write_log,
    write_timing,
)
from .settings import Settings, net_config, siamese_seed
from .stage import train
from .trainer import Trainer, TrainState, initial_branch, lr_at
from .validation import Evaluator, best_threshold, embed_frames, pair_distances, roc_auc

__all__ = [
    "CKPT_MAGIC",
    "INIT_FILE",
    "LOG_COLUMNS",
    "MODALITY_OF_NET",
    "MODEL_FORMAT",
    "NORM_MEAN",
    "NORM_SCALE",
    "TIMING_FILE",
    "BatchLabels",
    "Evaluator",
    "Settings",
    "IterationBatches",
    "TrainState",
    "Trainer",
    "arch_args",
    "best_threshold",
    "build_branch",
    "checkpoints",
    "contrastive_loss",
    "contrastive_loss_from_distances",
    "embed_frames",
    "embedding_metric",
    "fingerprint",
    "init_weights",
    "initial_branch",
    "load_checkpoint",
    "load_model",
    "lr_at",
    "make_loader",
    "mine_triplets",
    "multi_similarity_loss",
    "net_config",
    "siamese_seed",
    "normalise",
    "pair_distances",
    "pair_forward",
    "pairs_digest",
    "plot_loss",
    "ranking_loss",
    "roc_auc",
    "save_checkpoint",
    "save_model",
    "train",
    "triplet_loss",
    "write_log",
    "write_timing",
]
