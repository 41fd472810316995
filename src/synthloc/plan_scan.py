"""The scan part of the workflow plan (`Plan` inherits it): the `scans:` entries, their sources and halves."""

from __future__ import annotations

from pathlib import Path

from .utils import SynthlocError


def source_of(entry: dict, half: str) -> tuple[str, str, dict]:
    """(format, path, reader options) of a half: the query's own sequence when it names a path, else the entry's."""
    sel = entry[half]
    if half == "query" and sel.get("path"):
        return sel.get("format") or entry["format"], sel["path"], dict(sel.get("reader") or {})
    return entry["format"], entry["path"], dict(entry.get("reader") or {})


def shares_source(entry: dict) -> bool:
    """Whether the query half is selected from the mapping half's own sequence."""
    return not entry["query"].get("path")


class ScanPlanning:
    """Needs `self.config` and `self.data_path` (from `Plan`)."""

    def scans(self) -> list[str]:
        """The scans' names, in config order (unique: checked)."""
        names = [e["name"] for e in self.config.get("scans") or []]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise SynthlocError(f"config key scans: {', '.join(dup)} defined twice")
        return names

    def scan(self, name: str) -> dict:
        for e in self.config.get("scans") or []:
            if e["name"] == name:
                return e
        raise SynthlocError(f"config key scans: no scan named {name!r} (have: {', '.join(self.scans()) or 'none'})")

    def scan_source(self, name: str, half: str) -> Path:
        """The source folder of a scan's half: the query's own sequence when it names a path, else the entry's."""
        _, path, _ = source_of(self.scan(name), half)
        p = self.data_path(path)
        if not p.is_dir():
            key = f"scans[{name}].query.path" if half == "query" and self.scan(name)["query"].get("path") else "path"
            raise SynthlocError(
                f"config key {key} of scan {name}: source folder {p} not found (relative to the config key "
                f"data_root {self.config['data_root']!r} unless absolute)"
            )
        return p

    def scan_pattern(self) -> str:
        """A wildcard regex matching exactly the scans' names (one that matches nothing without any)."""
        return "|".join(self.scans()) or "(?!x)x"
