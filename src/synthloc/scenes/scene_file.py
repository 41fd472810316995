"""scene.yaml: writing it, and reading it back with its free-space grid (`read_scene`).

Light on purpose, like `free_space`: the trajectory planner reads scenes through this module without loading
the room generator. The header line written into scene.yaml still names `synthloc/scenes.py` (the module this
package was split from): changing it would change every scene.yaml's bytes.
"""

from __future__ import annotations

from pathlib import Path

from ..utils import SynthlocError, atomic_write
from .free_space import FreeSpace


def write_scene_yaml(path, meta: dict) -> None:
    import yaml

    with atomic_write(path, "w") as fh:
        fh.write("# synthloc scene: metres, z up; see docs/architecture.md and synthloc/scenes.py\n")
        yaml.safe_dump(meta, fh, sort_keys=False, default_flow_style=None, width=120)


def read_scene(scene_yaml: str | Path) -> tuple[dict, FreeSpace]:
    """Read a scene's `scene.yaml` and its free-space grid (the PNG next to it)."""
    from ..utils import read_yaml

    scene_yaml = Path(scene_yaml)
    meta = read_yaml(scene_yaml, "scene file")
    if not isinstance(meta, dict) or "free_space" not in meta:
        raise SynthlocError(f"{scene_yaml}: not a synthloc scene.yaml (no free_space entry)")
    fs = FreeSpace.from_meta(meta["free_space"], scene_yaml.parent / meta["free_space"]["file"])
    return meta, fs
