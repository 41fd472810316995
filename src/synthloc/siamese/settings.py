"""The `siamese` config block as a typed object: what one Siamese net trains with.

`Settings.from_config` fills what a (possibly partial) block leaves out from the schema, the one source of the
defaults, and validates it; the trainer, the learning-rate schedule and the branch builder read attributes, so a
mistyped key fails where the block is read, naming `siamese.<key>`, instead of deep inside a training run.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from .. import schema as slschema
from ..utils import SynthlocError


@dataclass(frozen=True)
class Settings:
    """One net's `siamese` settings (see config/README.md "siamese" for what each key means)."""

    input_size: int
    width: float
    embedding_dim: int
    margin: float
    positive_overlap: float
    iterations: int
    rgb_iterations: int | None
    batch_size: int
    lr: float
    momentum: float
    weight_decay: float
    warmup: int
    lr_steps: list
    lr_gamma: float
    lrn: bool
    dropout: float
    augment: bool
    checkpoint_every: int
    keep_checkpoints: int
    val_every: int
    val_pairs: int
    threshold_pairs: int
    workers: int
    precision: str  # auto | fp32 | bf16 (synthloc.precision)
    channels_last: object  # auto | True | False
    backbone: str  # alexnet | efficientnet_lite0
    init: str  # random | imagenet (efficientnet_lite0 only)
    loss: str  # contrastive | triplet | multi_similarity (synthloc.siamese.losses)
    triplet_margin: float
    triplet_mining: str  # semihard | hardest
    ms_alpha: float
    ms_beta: float
    ms_lambda: float
    ms_epsilon: float
    cross_room_negatives: bool

    @classmethod
    def from_config(cls, block: dict | Settings | None) -> Settings:
        """From a `siamese` block (as `net_config` gives it for one net); missing keys take the schema's default."""
        if isinstance(block, Settings):
            return block
        c = slschema.complete(block, "siamese")
        out = cls(**{f.name: c[f.name] for f in fields(cls)})
        out.check()
        return out

    def check(self) -> None:
        """Combinations the schema cannot express: ImageNet weights exist only for EfficientNet-Lite0 (the
        wheel's); no AlexNet ImageNet weights ship with the project, and none are downloaded."""
        if self.init == "imagenet" and self.backbone != "efficientnet_lite0":
            raise SynthlocError(
                f"config key siamese.init: imagenet needs siamese.backbone: efficientnet_lite0 (backbone "
                f"{self.backbone!r} has no ImageNet weights in the project; use init: random)"
            )

    def as_dict(self) -> dict:
        return asdict(self)


def net_config(cfg: dict, net: str) -> dict:
    """The `siamese` config block as `net` ("depth" / "rgb") trains with it: the RGB net takes
    `rgb_iterations` when that is set (it has a smaller budget in the default run). A plain dict: the rule's
    params and runtime read it."""
    out = dict(cfg)
    out.pop("seed", None)  # the rule's `seed` param carries it (`siamese_seed`)
    if net == "rgb" and out.get("rgb_iterations"):
        out["iterations"] = int(out["rgb_iterations"])
    return out


def siamese_seed(config: dict) -> int:
    """The seed the Siamese nets train with: `siamese.seed`, or the top-level `seed` when that is null."""
    own = (config.get("siamese") or {}).get("seed")
    return int(config["seed"] if own is None else own)
