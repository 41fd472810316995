"""`joint/models.json`: the calibrated joint models, written by the summarise_joint stage (`joint.summary`) and read
by the evaluation, the report and the studies.

Layout: {"response": "O", "intensity": {"file": the I term's descriptor file, "method": its method name},
"calibration": [sequence keys], "n_bootstrap", "bootstrap_pairs", "balance_overlap", "seed", "bootstrap_seed",
"mm": the MM settings, "ols", "coefficients", "monotone", "slopes", "models": {model text: {"terms": [...], "OLS":
{term: coefficient}, "MM": {term: coefficient}, "intensity": the method its I term was fitted on, ...}}}.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..utils import SynthlocError, atomic_write

RELPATH = "joint/models.json"
ESTIMATORS = ("OLS", "MM")
INTENSITY_METHODS = {"intensity": "Intensity", "intensity_imagenet": "Intensity-ImageNet"}  # file stem -> method


def write(path: str | Path, doc: dict) -> dict:
    """Write the models document (indented JSON, atomically) after checking it as `read` would; return it."""
    check(doc, path)
    with atomic_write(path, "w") as fh:
        fh.write(json.dumps(doc, indent=2) + "\n")
    return doc


def check(doc: dict, path: str | Path) -> dict:
    """The models document `doc` (from `path`) is well formed: every model names its terms, the intensity method
    its I term was fitted on, and each estimator's coefficients of exactly those terms."""
    models = doc.get("models") if isinstance(doc, dict) else None
    if not isinstance(models, dict):
        raise SynthlocError(f"{path}: not a joint models file (no 'models' mapping)")
    for text, m in models.items():
        if not isinstance(m, dict) or "terms" not in m:
            raise SynthlocError(f"{path}: model {text}: no terms")
        if m.get("intensity") not in INTENSITY_METHODS.values():
            raise SynthlocError(
                f"{path}: model {text}: intensity method {m.get('intensity')!r} is not one of "
                f"{', '.join(INTENSITY_METHODS.values())} (a models file from an older run? rerun summarise_joint)"
            )
        for est in ESTIMATORS:
            if est in m and set(m[est]) != set(m["terms"]):
                raise SynthlocError(f"{path}: model {text} ({est}) lacks coefficients of {m['terms']}")
    return doc


def read(path: str | Path) -> dict:
    """models.json, checked (`check`)."""
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, ValueError) as e:
        raise SynthlocError(f"{path}: not a joint models file ({e})") from None
    return check(doc, path)
