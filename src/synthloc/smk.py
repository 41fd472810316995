"""The one helper every `workflow/scripts/*.py` entry point uses: `stage(snakemake)` runs the rule's entry
(`synthloc.stage`), inside `run`.

It sends logging and stderr to the rule's log, sets threads from Snakemake, and turns a `SynthlocError` into
one clear line (and exit status 1) instead of a traceback. SIGINT and SIGTERM stop the job through
`synthloc.interrupt` (its atomic writes clean up; a training loop first saves a checkpoint), also with one line
and exit status 128 + the signal number.
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Callable

from . import interrupt
from .utils import SynthlocError, set_threads, setup_logging

log = logging.getLogger("synthloc")


def run(snakemake, main: Callable[[object], None]) -> None:
    """Run `main(snakemake)` with logging to `snakemake.log[0]` and threads from `snakemake.threads`."""
    log_path = snakemake.log[0] if len(snakemake.log) else None
    stderr_fh = None
    if log_path:
        setup_logging(log_path)
        # tqdm, warnings and anything else printed to stderr also go to the log
        stderr_fh = open(log_path, "a", buffering=1)
        sys.stderr = stderr_fh
        setup_logging(None)
        handler = logging.StreamHandler(stderr_fh)
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        logging.getLogger().handlers = [handler]
    else:
        setup_logging(None)
    threads = int(getattr(snakemake, "threads", 1) or 1)
    set_threads(threads)
    rule = getattr(snakemake, "rule", "?")
    log.info("rule %s: threads=%d", rule, threads)
    t0 = time.perf_counter()
    interrupt.install()
    try:
        main(snakemake)
    except SynthlocError as e:
        log.error("%s", e)
        print(f"synthloc error in rule {rule}: {e}", file=sys.__stderr__)
        sys.exit(1)
    except interrupt.Interrupted as e:
        log.error("%s", e)
        print(f"synthloc: rule {rule} interrupted: {e}", file=sys.__stderr__)
        interrupt.exit_now(e.exit_status)
    log.info("rule %s done in %.1f s", rule, time.perf_counter() - t0)


def stage(snakemake) -> None:
    """The whole of a rule's script: run the rule's entry `main(conf, inputs, outputs, threads)` (`synthloc.stage`:
    conf = the rule's wildcards and params without `code`) under `run`'s logging and error handling."""
    from . import stage as stages

    def main(smk) -> None:
        stages.run(smk.rule, stages.conf_of(smk.wildcards, smk.params), smk.input, smk.output, smk.threads)

    run(snakemake, main)
