"""Real RGB-D datasets as sources: one dispatch over the format readers, and the import to a TUM folder.

`read_dataset(format, path, **options)` returns the one in-memory `Sequence` type for every supported format
(TUM RGB-D, ICL-NUIM in its TUM-compatible PNG release and its original POV-Ray release, Microsoft 7-Scenes,
SUN3D). Every reader hands out the project's conventions: OpenCV camera axes with positive focal lengths,
camera-to-world poses, z-depth in metres, gravity as the world's down direction where the dataset knows it.

`import_sequence(seq, out_dir, stride)` writes such a sequence as the TUM folder every later stage reads
(`rgb/`, `depth/` uint16 PNG at 5000 = 1 m, the lists, `groundtruth.txt`, `camera.yaml`, `gravity.txt` when
known) plus `import.yaml`, which records where it came from, the frame counts, dropped frames, the gravity source
and what the reader did about the format's quirks (ICL's sign convention, 7-Scenes' unregistered colour, TUM's
lens distortion).

The helpers the format readers share (`read_matrix`, `camera_option`, `gravity_option`, ...) are in
`reader_common`, which imports no reader: the readers import it, and only this module imports the readers.
"""

from __future__ import annotations

import inspect
import logging
import os
import shutil
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ..geometry import TUM_DEPTH_SCALE, write_camera_yaml
from ..utils import SynthlocError, atomic_dir, atomic_write, progress
from .fingerprint import source_fingerprint  # noqa: F401  (the rules' parameter: `sl_datasets.source_fingerprint`)
from .sequence import Sequence

log = logging.getLogger(__name__)

FORMATS = ("tum", "icl_nuim", "icl_nuim_povray", "7scenes", "sun3d")
OUT_DEPTH_SCALE = TUM_DEPTH_SCALE  # imports are TUM folders


# -- dispatch -----------------------------------------------------------------------------------------------------
def _readers() -> dict:
    from . import icl, sevenscenes, sun3d, tum_rgbd

    return {
        "tum": tum_rgbd.read_tum_dataset,
        "icl_nuim": icl.read_icl_nuim,
        "icl_nuim_povray": icl.read_icl_povray,
        "7scenes": sevenscenes.read_sevenscenes,
        "sun3d": sun3d.read_sun3d,
    }


def reader_options(format: str) -> list[str]:
    """The options (keyword arguments besides the path) that the reader of `format` accepts."""
    fn = _reader(format)
    return [p for p in list(inspect.signature(fn).parameters)[1:]]


def _reader(format: str):
    readers = _readers()
    if format not in readers:
        raise SynthlocError(f"unknown dataset format {format!r} (known: {', '.join(FORMATS)})")
    return readers[format]


def read_dataset(format: str, path: str | Path, **options) -> Sequence:
    """Read a real RGB-D sequence of `format` at `path` into a `Sequence` (None-valued options are ignored).

    Options are format specific (see each reader; `reader_options(format)` lists them); an option the reader does
    not take is an error naming it.
    """
    fn = _reader(format)
    known = reader_options(format)
    options = {k: v for k, v in options.items() if v is not None}
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise SynthlocError(
            f"dataset format {format!r} takes no option {', '.join(unknown)} (it takes: {', '.join(known) or 'none'})"
        )
    path = Path(path)
    if not path.exists():
        raise SynthlocError(f"{path}: dataset folder not found")
    seq = fn(path, **options)
    seq.meta.setdefault("format", format)
    seq.meta.setdefault("source", str(path))
    return seq


# -- import to a TUM folder ---------------------------------------------------------------------------------------
def _raw_rgb(seq: Sequence) -> bool:
    """True when the sequence decodes colour files unchanged (they can be copied byte for byte)."""
    return type(seq)._decode_rgb is Sequence._decode_rgb


def _frame_names(timestamps: np.ndarray) -> list[str]:
    from .tum_folder import frame_name

    names = [frame_name(t, "") for t in timestamps]
    if len(set(names)) != len(names):
        raise SynthlocError("import: two frames have the same timestamp at microsecond precision")
    return names


def import_sequence(
    seq: Sequence,
    out_dir: str | Path,
    stride: int = 1,
    source: str | None = None,
    format: str | None = None,
    notes: list[str] | None = None,
    threads: int = 1,
    checks=None,
    source_root: str | None = None,
    where: str | None = None,
) -> dict:
    """Write every `stride`-th frame of `seq` as a TUM RGB-D folder `out_dir` (atomically); return import.yaml.

    Depth is written as uint16 PNG at 5000 = 1 m (values beyond 13.1 m become 0, i.e. missing); colour files are
    copied unchanged when the reader does not re-decode them (keeping JPEG as JPEG), else written as PNG.
    `checks` (a `synthloc.io.checks.Checks`, default the schema's) stops an implausible depth scale before anything
    is written; paths under `source_root` are recorded relative to it, prefixed by `source`, so that the same
    data imported in two clones gives the same files.
    """
    from .checks import Checks, check_depth, frame_stats
    from .tum_folder import write_gravity, write_sequence_lists

    sub = seq.subsample(stride)
    n = len(sub)
    if n == 0:
        raise SynthlocError(f"{seq.name}: no frames to import")
    names = _frame_names(sub.timestamps)
    has_rgb = all(p is not None for p in sub.rgb_paths)
    copy_rgb = has_rgb and _raw_rgb(sub)
    rgb_ext = [Path(p).suffix.lower() if copy_rgb else ".png" for p in sub.rgb_paths] if has_rgb else []
    clipped = np.zeros(n, dtype=np.int64)
    depth_range = np.zeros((n, 2))
    medians, valid = np.zeros(n), np.zeros(n)
    checks = checks if checks is not None else Checks.from_config(None)
    out_dir = Path(out_dir)
    with atomic_dir(out_dir) as tmp:
        (tmp / "depth").mkdir()
        if has_rgb:
            (tmp / "rgb").mkdir()

        def one(i: int) -> None:
            from .images import write_depth_png, write_rgb_png

            d = sub.depth(i)
            medians[i], valid[i] = frame_stats(d)
            v = d[d > 0]
            depth_range[i] = (v.min(), v.max()) if v.size else (0.0, 0.0)
            clipped[i] = int((d * OUT_DEPTH_SCALE > 65535).sum())
            write_depth_png(tmp / "depth" / f"{names[i]}.png", d, OUT_DEPTH_SCALE)
            if has_rgb:
                dst = tmp / "rgb" / f"{names[i]}{rgb_ext[i]}"
                if copy_rgb:
                    shutil.copyfile(sub.rgb_paths[i], dst)
                else:
                    write_rgb_png(dst, sub.rgb(i))

        with ThreadPoolExecutor(max(1, int(threads))) as ex:
            list(progress(ex.map(one, range(n)), total=n, desc=f"import {seq.name}"))
        check_depth(medians, valid, checks, where or source or seq.name, float(seq.depth_scale), "depth_scale")
        write_sequence_lists(
            tmp,
            sub.timestamps,
            [f"depth/{s}.png" for s in names],
            [f"rgb/{s}{e}" for s, e in zip(names, rgb_ext)] if has_rgb else None,
            poses=sub.poses,
            source=source or seq.name,
        )
        write_camera_yaml(tmp / "camera.yaml", sub.intrinsics, OUT_DEPTH_SCALE, rgb_registered=bool(sub.rgb_registered))
        if sub.gravity is not None:
            write_gravity(tmp / "gravity.txt", sub.gravity)
        info = _import_info(seq, sub, stride, source, format, notes, clipped, depth_range)
        if source_root:
            info = _relabel(info, str(source_root), str(source))
        import yaml

        with atomic_write(tmp / "import.yaml", "w") as fh:
            yaml.safe_dump(info, fh, sort_keys=False)
    _log_dropped(seq)
    log.info("imported %s: %d frames (every %d of %d read) to %s", seq.name, n, stride, len(seq), out_dir)
    return info


def _log_dropped(seq: Sequence) -> None:
    """A warning for frames the dataset lists but the reader could not use, with the count of each reason."""
    if seq.dropped:
        why = {k: v for k, v in (seq.meta.get("dropped_by") or {}).items() if v}
        reasons = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in why.items()) or "no reason recorded"
        log.warning("%s: %d listed frames dropped (%s); %d frames read", seq.name, seq.dropped, reasons, len(seq))


def _relabel(x, root: str, label: str):
    """Strings that start with the source folder's absolute path rewritten to start with its configured label."""
    if isinstance(x, dict):
        return {k: _relabel(v, root, label) for k, v in x.items()}
    if isinstance(x, list):
        return [_relabel(v, root, label) for v in x]
    if isinstance(x, str) and (x == root or x.startswith(root + os.sep)):
        return label + x[len(root) :]
    return x


def _import_info(seq, sub, stride, source, format, notes, clipped, depth_range) -> dict:
    meta = dict(seq.meta)
    valid = depth_range[depth_range[:, 1] > 0]
    # the first six plain keys are what the report's table of real sequences shows
    info = {
        "format": str(format or meta.get("format", "unknown")),
        "frames_read": int(len(seq)),
        "frames_written": int(len(sub)),
        "dropped": int(seq.dropped),
        "hha_gravity": "dataset" if seq.gravity is not None else "estimated",
        "rgb_registered": bool(seq.rgb_registered),
        "source": str(source or meta.get("source", seq.name)),
        "stride": int(stride),
        "dropped_by": {str(k): int(v) for k, v in (meta.pop("dropped_by", {}) or {}).items()},
        "gravity_source": str(seq.gravity_source),
        "gravity": [float(x) for x in seq.gravity] if seq.gravity is not None else None,
        "camera": sub.intrinsics.to_dict(),
        "depth_scale_source": float(seq.depth_scale),
        "depth_scale_written": OUT_DEPTH_SCALE,
        "depth_range_m": [round(float(valid[:, 0].min()), 4), round(float(valid[:, 1].max()), 4)]
        if len(valid)
        else [0.0, 0.0],
        "depth_pixels_beyond_13m": int(clipped.sum()),
        "notes": list(meta.pop("notes", [])) + list(notes or []),
    }
    meta.pop("source", None)
    meta.pop("format", None)
    frames = meta.pop("frames", None)
    if frames is not None and len(frames) == len(seq):
        info["source_frames"] = [str(f) for f in frames[::stride]]  # the dataset's id of each written frame
    info["reader"] = _plain(meta)
    return info


def _plain(x):
    """Meta values as YAML-safe plain Python (numpy scalars/arrays to lists and floats)."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, Path):
        return str(x)
    return x


# -- the workflow entry ---------------------------------------------------------------------------------------------
ENTRY_KEYS = ("dataset", "name", "format", "path", "stride", "roles")


def entry_options(entry: dict) -> dict:
    """The reader options of a config `datasets:` entry (every key but the generic ones)."""
    return {k: v for k, v in entry.items() if k not in ENTRY_KEYS}


def check_entries(entries: list) -> None:
    """Config `datasets:` entries whose options their format's reader does not take: an error naming the entry."""
    for k, e in enumerate(entries or []):
        known = set(reader_options(e["format"]))
        extra = sorted(set(entry_options(e)) - known)
        if extra:
            raise SynthlocError(
                f"config key datasets[{k}] ({e['dataset']}/{e['name']}): format {e['format']!r} "
                f"takes no option {', '.join(extra)} (it takes: {', '.join(sorted(known))})"
            )


def source_folder(plan, dataset: str, sequence: str) -> str:
    """The source folder of a config entry (a `synthloc.plan.Plan`); a clear error naming data_root if absent."""
    entry = plan.dataset(dataset, sequence)
    p = plan.data_path(entry["path"])
    if p.exists() and not p.is_dir():
        raise SynthlocError(
            f"datasets entry {dataset}/{sequence}: {p} is a file, not a folder (the entry's path "
            f"names the sequence's folder)"
        )
    if not p.exists():
        raise SynthlocError(
            f"datasets entry {dataset}/{sequence}: source folder {p} not found. Its path {entry['path']!r} is "
            f"relative to the config key data_root ({plan.config['data_root']!r}, resolved to "
            f"{plan.data_path('.')}); point data_root at the folder holding the datasets, or remove the entry"
        )
    return str(p)


def import_dataset(
    entry: dict,
    source: str | Path,
    out_dir: str | Path,
    threads: int = 1,
    checks: dict | None = None,
    where: str | None = None,
) -> dict:
    """Read the config entry's sequence at `source` and import it (with the entry's stride) to `out_dir`.

    The import records the source as the entry's `path` (relative to `data_root` unless absolute), not the
    absolute folder, and stops on an implausible depth scale (`checks`: the config's `checks` block). `where`
    names the source in errors (default: the config entry, `datasets entry <dataset>/<name>`)."""
    from .checks import Checks

    where = where or f"datasets entry {entry.get('dataset')}/{entry.get('name')}"
    source = Path(os.path.abspath(source))
    if source.is_file():
        raise SynthlocError(f"{where}: {source} is a file, not a folder (the entry's path names the sequence's folder)")
    if not source.exists():
        raise SynthlocError(
            f"{where}: source folder {source} not found (entry path {entry.get('path')!r} is "
            f"relative to the config key data_root unless absolute)"
        )
    try:
        seq = read_dataset(entry["format"], source, **entry_options(entry))
    except SynthlocError as e:
        raise SynthlocError(f"{where}: {e}") from None
    return import_sequence(
        seq,
        out_dir,
        int(entry.get("stride", 1)),
        source=str(entry.get("path") or source),
        format=entry["format"],
        threads=threads,
        checks=Checks.from_config(checks),
        source_root=str(source),
        where=f"{where} ({entry.get('path') or source})",
    )


def main(conf, inputs, outputs, threads: int = 1) -> None:
    """Rule import_dataset: the `datasets:` entry `entry` read from `source` into the TUM folder `folder`."""
    import_dataset(dict(conf["entry"]), inputs.source, outputs.folder, threads=threads, checks=dict(conf["checks"]))
