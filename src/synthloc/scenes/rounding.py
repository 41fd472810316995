"""Floats rounded for scene.yaml, so that its text is stable (the same scene gives the same bytes).

A module of its own because both the room (items, openings, lights) and the free-space metadata use it, and
the free-space side must not import the room generator.
"""

from __future__ import annotations

import numpy as np


def _r(v, nd: int = 6):
    """Floats rounded for YAML (stable text), recursively."""
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_r(x, nd) for x in v]
    if isinstance(v, (np.integer, int)) and not isinstance(v, bool):
        return int(v)
    if isinstance(v, (np.floating, float)):
        return round(float(v), nd) + 0.0
    return v
