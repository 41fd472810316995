"""A dataset folder's fingerprint: what it holds, cheaply, for a rule parameter that reruns an import when it changes.

The rule's input, the folder itself, does not change when its files do, so `import_dataset` and `fuse_scene` carry
`source_fingerprint(folder)` as a parameter: the number of files and a digest of every file's relative path, size
and modification time (no file is read). It runs at DAG time for every dataset of the config, so it must never
raise a traceback there and must see every change the reader would see:

- links are followed, to files and to folders (a `depth/` that is a link to a folder changed in place must
  re-import), with a guard against link cycles (a folder already walked is not walked again);
- a broken link, or a file or folder that cannot be read (permission), is warned about and skipped when the
  reader would not read it, and is an error naming it when it would: a file the dataset's own lists name
  (TUM's `rgb.txt` / `depth.txt` entries), or, for the formats that read every frame file in their folders,
  any image, depth or pose file;
- a folder with more than `MAX_FILES` files is refused (a `path` such as `../../..` would otherwise walk the disk).
"""

from __future__ import annotations

import hashlib
import logging
import os
from pathlib import Path

from ..utils import SynthlocError

log = logging.getLogger(__name__)

MAX_FILES = 500_000  # far above any RGB-D sequence (a full TUM sequence holds ~6,000 files)
LIST_FILES = ("rgb.txt", "depth.txt", "associate.txt", "associations.txt")  # TUM-style frame lists
FRAME_SUFFIXES = (".png", ".jpg", ".jpeg", ".depth", ".txt", ".pgm", ".ppm", ".exr")  # what globbing readers read


def listed_files(root: Path) -> set[str]:
    """Relative paths the folder's TUM-style lists name (`timestamp path` rows; comments skipped)."""
    out: set[str] = set()
    for name in LIST_FILES:
        try:
            text = (root / name).read_text(errors="replace")
        except OSError:
            continue
        for line in text.splitlines():
            tok = line.split()
            if tok and not tok[0].startswith("#"):
                out.update(os.path.normpath(t) for t in tok[1:] if not t.replace(".", "", 1).isdigit())
    return out


def needed_by_reader(rel: str, fmt: str | None, listed: set[str], folder: bool = False) -> bool:
    """Whether the reader of format `fmt` would read the file (or a file in the folder) at relative path `rel`:
    TUM reads what its lists name; the other formats glob their folders for frame files."""
    rel = os.path.normpath(rel)
    if rel in listed or (folder and any(p.startswith(rel + os.sep) for p in listed)):
        return True
    return fmt != "tum" and (folder or rel.lower().endswith(FRAME_SUFFIXES))


def _walk(root: Path, problems: list):
    """(relative path, stat) of every file under root, links followed, each real folder walked once; unreadable
    entries go to `problems` as (relative path, reason, is a folder)."""
    seen: set[tuple[int, int]] = set()

    def onerror(e: OSError) -> None:
        problems.append((os.path.relpath(e.filename, root), f"folder: {e.strerror or type(e).__name__}", True))

    for dirpath, dirnames, filenames in os.walk(root, onerror=onerror, followlinks=True):
        st = os.stat(dirpath)
        if (st.st_dev, st.st_ino) in seen:  # a link back to a folder already walked: a cycle or a duplicate
            dirnames[:] = []
            log.warning("%s: folder %s is a link to a folder already read; not read again", root, dirpath)
            continue
        seen.add((st.st_dev, st.st_ino))
        dirnames.sort()
        for name in sorted(filenames):
            full = os.path.join(dirpath, name)
            rel = os.path.relpath(full, root)
            try:
                yield rel, os.stat(full)
            except OSError as e:
                reason = "broken link" if os.path.islink(full) else (e.strerror or type(e).__name__)
                problems.append((rel, reason, False))


def source_fingerprint(folder: str | Path, fmt: str | None = None, where: str | None = None) -> dict:
    """{"files": n, "digest": 16 hex digits} of the folder's files (relative path, size, mtime), links followed.

    `fmt` (the entry's format) tells which broken or unreadable files the reader needs: those raise a
    SynthlocError naming the file (and `where`, the config entry); the others are warned about and skipped.
    """
    root = Path(folder)
    where = where or str(root)
    h, n, problems = hashlib.sha256(), 0, []
    for rel, st in _walk(root, problems):
        h.update(f"{rel}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
        n += 1
        if n > MAX_FILES:
            raise SynthlocError(
                f"{where}: {root} holds more than {MAX_FILES:,} files: not a dataset sequence folder (check its path)"
            )
    if problems:
        listed = listed_files(root)
        needed = [(rel, why) for rel, why, folder in problems if needed_by_reader(rel, fmt, listed, folder)]
        if needed:
            rel, why = needed[0]
            more = f" (and {len(needed) - 1} more)" if len(needed) > 1 else ""
            raise SynthlocError(f"{where}: {root / rel} cannot be read ({why}), and the reader needs it{more}")
        shown = ", ".join(f"{rel} ({why})" for rel, why, _ in problems[:5]) + (" ..." if len(problems) > 5 else "")
        log.warning("%s: skipped %d unreadable entries the reader does not use: %s", where, len(problems), shown)
        for rel, why, _ in problems:
            h.update(f"{rel}\0{why}\n".encode())
    return {"files": n, "digest": h.hexdigest()[:16]}
