"""Manifests of a run's artefacts (path, size, SHA-256) and their comparison.

`results/manifest.tsv` lists every file under `results/` so that two runs (local vs SLURM, two machines, two
dates) can be compared with one `diff`, or, naming what differs, with

    python -m synthloc.manifest compare A.tsv B.tsv [--only 'render/*' ...] [--exclude 'models/*' ...]
    python -m synthloc.manifest write RESULTS OUT.tsv [--exclude PATTERN ...]

The file is a TSV with the header `path<TAB>bytes<TAB>sha256`, one row per file, paths relative to the results
folder with `/` separators, sorted by path: the same tree always gives the same bytes. Patterns are shell globs
(`fnmatch`) matched against those relative paths; `*` also matches `/`, so `render/*` is the whole render tree.
"""

from __future__ import annotations

import argparse
import fnmatch
import hashlib
import os
import sys
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from .utils import SynthlocError, atomic_write

HEADER = ("path", "bytes", "sha256")
_CHUNK = 1 << 20


class Entry(NamedTuple):
    """One manifest row."""

    bytes: int
    sha256: str


@dataclass(frozen=True)
class Difference:
    """One way two manifests differ: `missing` (in A, not in B), `extra` (in B, not in A) or `changed`."""

    kind: str
    path: str
    a: Entry | None = None
    b: Entry | None = None

    def __str__(self) -> str:
        if self.kind == "missing":
            return f"missing: {self.path} (in A only)"
        if self.kind == "extra":
            return f"extra: {self.path} (in B only)"
        what = []
        if self.a.bytes != self.b.bytes:
            what.append(f"bytes {self.a.bytes} -> {self.b.bytes}")
        what.append(f"sha256 {self.a.sha256[:12]} -> {self.b.sha256[:12]}")
        return f"changed: {self.path} ({', '.join(what)})"


def matches(path: str, patterns: Iterable[str]) -> bool:
    """Whether the relative path matches any of the globs."""
    return any(fnmatch.fnmatchcase(path, p) for p in patterns)


def _select(entries: Mapping[str, Entry], only: Sequence[str], exclude: Sequence[str]) -> dict[str, Entry]:
    return {p: e for p, e in entries.items() if (not only or matches(p, only)) and not matches(p, exclude)}


def sha256_file(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's contents, read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def list_files(results_dir: str | os.PathLike, exclude: Sequence[str] = ()) -> list[str]:
    """Relative POSIX paths of the regular files under `results_dir` (symlinks to files followed, to folders
    not), sorted, without those matching `exclude`."""
    root = Path(results_dir)
    if not root.is_dir():
        raise SynthlocError(f"manifest: results folder {root} does not exist or is not a folder")
    out = []
    for dirpath, _dirnames, filenames in os.walk(root):
        rel_dir = Path(dirpath).relative_to(root)
        for name in filenames:
            full = Path(dirpath, name)
            if not full.is_file():
                continue  # broken link, socket, fifo
            rel = (rel_dir / name).as_posix()
            if not matches(rel, exclude):
                out.append(rel)
    return sorted(out)


def build_manifest(results_dir: str | os.PathLike, exclude: Sequence[str] = (), threads: int = 1) -> dict[str, Entry]:
    """Size and SHA-256 of every file under `results_dir` (hashing in `threads` threads: hashlib drops the GIL)."""
    root = Path(results_dir)
    paths = list_files(root, exclude)

    def entry(rel: str) -> Entry:
        full = root / rel
        return Entry(full.stat().st_size, sha256_file(full))

    with ThreadPoolExecutor(max(1, int(threads))) as pool:
        entries = list(pool.map(entry, paths))
    return dict(zip(paths, entries))


def format_manifest(entries: Mapping[str, Entry]) -> str:
    """The TSV text of a manifest, rows sorted by path."""
    lines = ["\t".join(HEADER)]
    for path in sorted(entries):
        if "\t" in path or "\n" in path:
            raise SynthlocError(f"manifest: file name {path!r} contains a tab or newline and cannot be listed")
        e = entries[path]
        lines.append(f"{path}\t{e.bytes}\t{e.sha256}")
    return "\n".join(lines) + "\n"


def write_manifest(
    results_dir: str | os.PathLike, out_path: str | os.PathLike, exclude: Sequence[str] = (), threads: int = 1
) -> dict[str, Entry]:
    """Write the manifest of every file under `results_dir` to `out_path` atomically and return its entries.

    The output file itself is never listed (it may live inside `results_dir`), nor files matching `exclude`.
    """
    root = Path(results_dir)
    out = Path(out_path)
    patterns = list(exclude)
    try:
        patterns.append(out.resolve().relative_to(root.resolve()).as_posix())
    except ValueError:
        pass  # the manifest is outside the results folder
    # The files are listed and hashed before the temporary of the atomic write exists, so it is never listed.
    entries = build_manifest(root, patterns, threads=threads)
    text = format_manifest(entries)
    with atomic_write(out, "w") as fh:
        fh.write(text)
    return entries


def read_manifest(path: str | os.PathLike) -> dict[str, Entry]:
    """Parse a manifest TSV; SynthlocError naming the file and line when it is malformed."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except OSError as e:
        raise SynthlocError(f"manifest {path}: cannot read ({e.strerror})") from None
    if not lines or tuple(lines[0].split("\t")) != HEADER:
        raise SynthlocError(f"manifest {path}, line 1: expected the header {'<TAB>'.join(HEADER)}")
    entries: dict[str, Entry] = {}
    for n, line in enumerate(lines[1:], start=2):
        parts = line.split("\t")
        if len(parts) != 3:
            raise SynthlocError(f"manifest {path}, line {n}: expected 3 tab-separated fields, got {len(parts)}")
        rel, size, digest = parts
        if not size.isdigit():
            raise SynthlocError(f"manifest {path}, line {n}: bytes must be a non-negative integer, got {size!r}")
        if len(digest) != 64 or any(c not in "0123456789abcdef" for c in digest):
            raise SynthlocError(f"manifest {path}, line {n}: sha256 must be 64 lowercase hex digits")
        if rel in entries:
            raise SynthlocError(f"manifest {path}, line {n}: {rel} is listed twice")
        entries[rel] = Entry(int(size), digest)
    return entries


def _as_entries(m: str | os.PathLike | Mapping[str, Entry]) -> Mapping[str, Entry]:
    return m if isinstance(m, Mapping) else read_manifest(m)


def compare_manifests(
    a: str | os.PathLike | Mapping[str, Entry],
    b: str | os.PathLike | Mapping[str, Entry],
    only: Sequence[str] = (),
    exclude: Sequence[str] = (),
) -> list[Difference]:
    """Differences between manifests `a` and `b` (paths to TSVs or entry mappings), sorted by path.

    `only` restricts the comparison to paths matching any of its globs (e.g. the geometry stages), `exclude`
    drops paths (e.g. files known not to be deterministic). An empty list means the two agree.
    """
    ea = _select(_as_entries(a), only, exclude)
    eb = _select(_as_entries(b), only, exclude)
    diffs = []
    for path in sorted(ea.keys() | eb.keys()):
        if path not in eb:
            diffs.append(Difference("missing", path, a=ea[path]))
        elif path not in ea:
            diffs.append(Difference("extra", path, b=eb[path]))
        elif ea[path] != eb[path]:
            diffs.append(Difference("changed", path, a=ea[path], b=eb[path]))
    return diffs


def main(argv: Sequence[str] | None = None) -> int:
    """CLI: `write RESULTS OUT` (exit 0) and `compare A B` (exit 1 when they differ, 2 on bad input)."""
    ap = argparse.ArgumentParser(prog="python -m synthloc.manifest", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    w = sub.add_parser("write", help="write the manifest of a results folder")
    w.add_argument("results")
    w.add_argument("out")
    w.add_argument("--exclude", action="append", default=[], metavar="GLOB", help="leave out matching paths")
    w.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    c = sub.add_parser("compare", help="name what differs between two manifests")
    c.add_argument("a")
    c.add_argument("b")
    c.add_argument("--only", action="append", default=[], metavar="GLOB", help="compare matching paths only")
    c.add_argument("--exclude", action="append", default=[], metavar="GLOB", help="ignore matching paths")
    args = ap.parse_args(argv)
    try:
        if args.cmd == "write":
            entries = write_manifest(args.results, args.out, exclude=args.exclude, threads=args.threads)
            print(f"{args.out}: {len(entries)} files, {sum(e.bytes for e in entries.values())} bytes")
            return 0
        diffs = compare_manifests(args.a, args.b, only=args.only, exclude=args.exclude)
    except SynthlocError as e:
        print(f"synthloc.manifest: {e}", file=sys.stderr)
        return 2
    for d in diffs:
        print(d)
    if diffs:
        counts = {k: sum(d.kind == k for d in diffs) for k in ("missing", "extra", "changed")}
        print(f"{len(diffs)} differences ({', '.join(f'{v} {k}' for k, v in counts.items())})", file=sys.stderr)
        return 1
    n = len(_select(read_manifest(args.a), args.only, args.exclude))
    print(f"manifests agree ({n} files)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
