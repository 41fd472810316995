"""What the configuration says about PoseNet: the input kinds (`INPUTS`) and the rooms (`rooms`).

`INPUTS` lists the input kinds `posenet.inputs` may name (`data.channels` checks against it); `rooms` turns the
config's `posenet_train` / `posenet_test` sequences into rooms, and posenet.smk calls it while the workflow is
parsed, so this module imports nothing heavy. It is also all that `data` needs from the package: with it out of
`__init__`, `data` imports it without importing the package back (which was an import cycle).
"""

from __future__ import annotations

INPUTS = ("single", "triple", "normals", "jet", "rgb")


def rooms(plan, results: str = "results") -> dict[str, dict[str, list[str]]]:
    """The PoseNet rooms of a config: {room: {"train": [TUM folders], "test": [TUM folders]}}.

    The synthetic room is `posenet.scene`: training folders are its posenet_train renders with lights on, test
    folders its posenet_test renders dim. A real dataset whose `datasets:` entries include both posenet_train
    and posenet_test sequences is a room of its own, named by the dataset, with the imported folders as they are.
    """
    from ..utils import SynthlocError

    out: dict[str, dict[str, list[str]]] = {}
    for split, role in (("train", "posenet_train"), ("test", "posenet_test")):
        for k in plan.sequences(role):
            if k.synthetic:
                room = plan.posenet_scene
                folder = f"{results}/render/{k.dataset}/{k.sequence}/{'on' if split == 'train' else 'dim'}"
            else:
                room, folder = k.dataset, f"{results}/datasets/{k.dataset}/{k.sequence}"
            out.setdefault(room, {"train": [], "test": []})[split].append(folder)
    for room, splits in out.items():
        for split in ("train", "test"):
            if not splits[split]:
                raise SynthlocError(f"config key datasets: PoseNet room {room!r} has no posenet_{split} sequence "
                                    f"(a real dataset feeds PoseNet only with both posenet_train and posenet_test)")
    return out
