"""TUM pose files: `timestamp tx ty tz qx qy qz qw` rows, camera-to-world, '#' comments.

The reader validates every row and names the file and line of the first problem, so a user's pose file with the
wrong layout fails with a message that says where. The writer uses fixed float formats so that the same poses
give byte-identical files (the geometry stages must rerun byte for byte), and writes atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geometry import poses_from_tum, poses_to_tum
from ..utils import SynthlocError, atomic_write

QUAT_TOL = 1e-3  # |q| may differ from 1 by this much (files print 4-9 digits)
HEADER = "# timestamp tx ty tz qx qy qz qw (camera-to-world; camera x right, y down, z forward)"


def read_tum_poses(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a TUM pose file -> (timestamps (N,) float64, T_wc (N, 4, 4) float64).

    Blank lines and lines starting with '#' are skipped. Raises SynthlocError naming file and line for a row
    without exactly 8 columns, a value that is not a finite number, a quaternion whose norm differs from 1 by more
    than 1e-3, or a timestamp not larger than the one before; also for a missing file or a file without poses.
    Quaternions are normalised before conversion.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise SynthlocError(f"{path}: cannot read pose file ({e})") from None
    rows, lines = _parse_rows(path, text)
    if not rows:
        raise SynthlocError(f"{path}: no poses (expected rows 'timestamp tx ty tz qx qy qz qw')")
    data = np.array(rows, dtype=np.float64)
    line_no = np.array(lines)
    _check_values(path, data, line_no)
    return data[:, 0].copy(), poses_from_tum(data[:, 1:8])


def _parse_rows(path: Path, text: str) -> tuple[list[list[float]], list[int]]:
    """Split the non-comment lines into 8 floats each, with their 1-based line numbers."""
    rows: list[list[float]] = []
    lines: list[int] = []
    for k, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.replace(",", " ").split()
        if len(parts) != 8:
            raise SynthlocError(
                f"{path}:{k}: expected 8 columns 'timestamp tx ty tz qx qy qz qw', got {len(parts)}: {s[:80]!r}"
            )
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            raise SynthlocError(f"{path}:{k}: not a number in {s[:80]!r}") from None
        lines.append(k)
    return rows, lines


def _check_values(path: Path, data: np.ndarray, line_no: np.ndarray) -> None:
    """Finite values, unit quaternions, strictly increasing timestamps (vectorised; first bad row reported)."""
    bad = ~np.isfinite(data).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise SynthlocError(f"{path}:{line_no[k]}: NaN or infinite value in the pose row")
    qn = np.linalg.norm(data[:, 4:8], axis=1)
    bad = np.abs(qn - 1.0) > QUAT_TOL
    if bad.any():
        k = int(np.argmax(bad))
        raise SynthlocError(
            f"{path}:{line_no[k]}: quaternion (qx qy qz qw) has norm {qn[k]:.6f}, not 1 "
            f"(tolerance {QUAT_TOL}); is the column order 'timestamp tx ty tz qx qy qz qw'?"
        )
    dt = np.diff(data[:, 0])
    bad = dt <= 0
    if bad.any():
        k = int(np.argmax(bad)) + 1
        raise SynthlocError(
            f"{path}:{line_no[k]}: timestamp {data[k, 0]:.6f} is not larger than the previous "
            f"one ({data[k - 1, 0]:.6f}); timestamps must increase"
        )


def format_tum_poses(timestamps: np.ndarray, T_wc: np.ndarray, comment: str | None = None) -> str:
    """The text of a TUM pose file: '%.6f' timestamps, '%.9f' values, qw >= 0, optional '#' comment lines."""
    ts = np.asarray(timestamps, dtype=np.float64).reshape(-1)
    T_wc = np.asarray(T_wc, dtype=np.float64)
    if T_wc.ndim != 3 or T_wc.shape[1:] != (4, 4) or T_wc.shape[0] != ts.shape[0]:
        raise ValueError(f"write_tum_poses: need N timestamps and (N, 4, 4) poses, got {ts.shape} and {T_wc.shape}")
    if not (np.isfinite(ts).all() and np.isfinite(T_wc).all()):
        raise ValueError("write_tum_poses: NaN or infinite pose values")
    if ts.size > 1 and np.any(np.diff(ts) <= 0):
        raise ValueError("write_tum_poses: timestamps must increase")
    # rounding, then + 0.0, turns tiny negatives into 0.0 so that printed zeros never carry a sign
    rows = np.round(poses_to_tum(T_wc), 9) + 0.0
    head = [f"# {c}" for c in (comment or "").splitlines() if c.strip()] + [HEADER]
    body = [f"{t:.6f} " + " ".join(f"{v:.9f}" for v in r) for t, r in zip(np.round(ts, 6) + 0.0, rows)]
    return "\n".join(head + body) + "\n"


def write_tum_poses(path: str | Path, timestamps: np.ndarray, T_wc: np.ndarray, comment: str | None = None) -> None:
    """Write poses to a TUM file atomically, byte-reproducibly (see `format_tum_poses`)."""
    text = format_tum_poses(timestamps, T_wc, comment)
    with atomic_write(path, "w") as fh:
        fh.write(text)
