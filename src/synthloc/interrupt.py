"""Stopping on SIGINT / SIGTERM: promptly, cleanly, and at a step boundary where a loop can resume.

Ctrl-C in a terminal sends SIGINT to Snakemake and to every job in its process group; a cluster scheduler or
`kill -- -PGID` sends SIGTERM. By default SIGTERM ends Python at once (no `finally`, so atomic writes leave their
temporary files), and SIGINT raises KeyboardInterrupt wherever the interpreter happens to be (mid-step, or in a
thread pool that then runs its whole queue before it returns).

`install()` (called by `synthloc.smk.run` for every workflow job) makes both signals raise `Interrupted`, a
BaseException that no `except Exception` swallows, so the job unwinds through its atomic writes and ends with one
line and exit status 128 + the signal number. A loop that can stop cleanly wraps itself in `stoppable()`: there
the first signal only sets a flag, the loop checks `requested()` after each step, saves what it needs to resume
and raises `Interrupted` itself; a second signal raises at once. `cancelling_pool` is a thread pool that, when
interrupted, drops its queued tasks instead of running them all before it lets go.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor

log = logging.getLogger("synthloc")

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_STATE = {"signum": None, "polling": 0}


class Interrupted(BaseException):
    """Raised when SIGINT or SIGTERM stops a job; `exit_status` is the shell's 128 + signal number."""

    def __init__(self, signum: int, message: str):
        super().__init__(message)
        self.signum = int(signum)
        self.exit_status = 128 + self.signum


def signal_name(signum: int) -> str:
    return signal.Signals(signum).name


def _handler(signum, frame) -> None:
    if _STATE["polling"] > 0 and _STATE["signum"] is None:
        _STATE["signum"] = signum
        log.warning("%s received: stopping after the current step (send it again to stop at once)", signal_name(signum))
        return
    raise Interrupted(signum, f"stopped by {signal_name(signum)}")


def install() -> None:
    """Make SIGINT and SIGTERM raise `Interrupted` (or, inside `stoppable()`, set the flag). Main thread only:
    elsewhere Python cannot take signals, and this does nothing."""
    if threading.current_thread() is not threading.main_thread():
        return
    for s in SIGNALS:
        signal.signal(s, _handler)


def requested() -> int | None:
    """The signal number that asked a `stoppable()` loop to stop, or None."""
    return _STATE["signum"]


def stop(where: str, what_next: str) -> Interrupted:
    """The `Interrupted` a loop raises once it has saved its state: one line saying where and what to do."""
    signum = _STATE["signum"] or signal.SIGINT
    return Interrupted(signum, f"{where}: stopped by {signal_name(signum)}; {what_next}")


@contextlib.contextmanager
def stoppable() -> Iterator[None]:
    """Within the block the first SIGINT / SIGTERM only sets `requested()`; the previous handlers come back after.
    The flag is cleared on entry, so that a signal left over from an earlier loop in the process does not stop
    this one."""
    main = threading.current_thread() is threading.main_thread()
    previous = {s: signal.getsignal(s) for s in SIGNALS} if main else {}
    _STATE["signum"] = None
    _STATE["polling"] += 1
    try:
        if main:
            for s in SIGNALS:
                signal.signal(s, _handler)
        yield
    finally:
        _STATE["polling"] -= 1
        _STATE["signum"] = None
        for s, h in previous.items():
            signal.signal(s, h)


def exit_now(status: int) -> None:
    """End the process with `status` once an `Interrupted` has unwound (its `finally` blocks ran, its files are
    closed): flush the logs and stdio, then skip the interpreter's teardown, which takes seconds after torch has
    been imported (2.4 s measured on a loaded 2-core machine) and does nothing a stopped job needs."""
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(status)


@contextlib.contextmanager
def cancelling_pool(threads: int) -> Iterator[ThreadPoolExecutor]:
    """A ThreadPoolExecutor that, when its block raises (an interrupt, an error), cancels the tasks not yet
    started and waits only for the running ones (`with ThreadPoolExecutor()` would run the whole queue first)."""
    ex = ThreadPoolExecutor(max(1, int(threads)))
    try:
        yield ex
    except BaseException:
        ex.shutdown(wait=True, cancel_futures=True)
        raise
    ex.shutdown(wait=True)
