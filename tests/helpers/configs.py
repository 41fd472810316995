"""Config overlays for the plan and fusion tests: the default config with the real-kitchen PoseNet room."""

from __future__ import annotations

import copy
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
DEPTH = ["single", "triple", "normals", "jet"]  # the kitchen room's PoseNet inputs


KITCHEN_ROOM = {
    "fusion": [
        {
            "name": "redkitchen_fused",
            "format": "7scenes",
            "path": "7scenes/redkitchen",
            "every": 20,
            "offset": 0,
            "test_offset": 10,
            "trajectories": 3,
            "free_radius_at_cameras": 0.3,
            "camera": {"width": 640, "height": 480, "fx": 585.0, "fy": 585.0, "cx": 320.0, "cy": 240.0},
        }
    ],
    "room": {"scene": "redkitchen_fused", "test_sets": [{"name": "real", "source": "held_out"}], "inputs": DEPTH},
}


def default_config() -> dict:
    """The default config with the real-kitchen PoseNet room it had until the scan replaced it (issue 23): a fused
    7-Scenes kitchen, trained on renders of 3 planned paths, tested on its held-out real depth."""
    c = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())
    kitchen = copy.deepcopy(KITCHEN_ROOM)  # tests change what they get
    c["fusion"] = kitchen["fusion"]
    c["posenet"]["rooms"] = [*c["posenet"]["rooms"], kitchen["room"]]
    c["roles"]["posenet_train"] = [*c["roles"]["posenet_train"], *(f"redkitchen_fused/t0{k}" for k in range(3))]
    return c
