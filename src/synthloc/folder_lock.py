"""One writer per folder: an exclusive `fcntl.flock` on `<folder>/.lock`, held for the life of a job.

Snakemake's own locks do not protect a folder that a job writes outside its declared outputs (a training job's
checkpoints): a second Snakemake in the same working directory deletes the whole `.snakemake/locks` (Snakemake
9.27's `_delete_locks`), after which a third would start the same job again. This lock is the job's own: taken
without waiting (a second job stops at once with a line naming the folder and the holder's pid), released by the
kernel when the process ends in any way, kill -9 included, so it can never go stale. The lock file is never
deleted (deleting it would let a newcomer lock a new file while the holder still holds the old one). A forked
child (a DataLoader worker) closes its copy of the descriptor at once: the lock belongs to the job's process, and a
worker outliving a killed trainer for a few seconds must not keep it.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from .utils import SynthlocError

LOCK_FILE = ".lock"
_HELD: set[int] = set()  # descriptors of the locks this process holds


def _close_in_child() -> None:
    """After a fork: close the child's copies of the held locks' descriptors (closing a copy does not unlock the
    parent's; only LOCK_UN or closing every copy does)."""
    for fd in list(_HELD):
        try:
            os.close(fd)
        except OSError:
            pass
    _HELD.clear()


os.register_at_fork(after_in_child=_close_in_child)


@contextlib.contextmanager
def hold(folder: str | os.PathLike, what: str) -> Iterator[Path]:
    """Hold the exclusive lock on `folder` (created if missing) for the block; `what` names the job in the
    message a second holder gets. Raises SynthlocError at once when another process holds it."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_FILE
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
            raise SynthlocError(
                f"{folder}: another {what} (pid {holder}) is using this folder; two jobs writing one folder would "
                f"corrupt it, so this one stops (two Snakemake processes in one working directory? let the other "
                f"finish, or stop it)"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        _HELD.add(fd)
        yield path
    finally:
        _HELD.discard(fd)
        os.close(fd)  # closing the descriptor releases the lock
