"""Which training pairs each iteration sees, and the DataLoader that fetches their frames.

`IterationBatches` makes the rows of iteration t a function of (seed, number of pairs, batch size, t) only: the
epochs are permutations seeded by (seed, epoch). That is what lets a run resumed from the checkpoint of iteration
k see exactly the batches an uninterrupted run would. `make_loader` hands those rows to `contracts.shards.PairBatches`
(which gathers the uint8 frames of a batch from the memory-mapped frame files) in a torch DataLoader, optionally
from worker processes. The pair tables and frame files themselves belong to `synthloc.shards`.
"""

from __future__ import annotations

import numpy as np

from ..contracts.shards import PairBatches, PairSet
from ..utils import SynthlocError, rng, stable_seed


class IterationBatches:
    """The batch of pair rows for each iteration in [start, stop): epoch permutations seeded by (seed, epoch).

    The rows of iteration t depend only on (seed, n, batch, t), so a resumed run sees the same batches.
    """

    def __init__(self, n: int, batch: int, seed: int, start: int, stop: int):
        if n < 1:
            raise SynthlocError("siamese: no training pairs")
        self.n, self.batch, self.seed, self.start, self.stop = n, batch, seed, start, stop
        self._perm: dict[int, np.ndarray] = {}

    def _permutation(self, epoch: int) -> np.ndarray:
        if epoch not in self._perm:
            self._perm = {k: v for k, v in self._perm.items() if k >= epoch - 1}
            self._perm[epoch] = rng(self.seed, "siamese-batches", epoch).permutation(self.n)
        return self._perm[epoch]

    def rows(self, t: int) -> np.ndarray:
        pos = t * self.batch + np.arange(self.batch, dtype=np.int64)
        epoch, off = np.divmod(pos, self.n)
        out = np.empty(self.batch, np.int64)
        for e in np.unique(epoch):
            sel = epoch == e
            out[sel] = self._permutation(int(e))[off[sel]]
        return out

    def __iter__(self):
        for t in range(self.start, self.stop):
            yield self.rows(t)

    def __len__(self) -> int:
        return max(0, self.stop - self.start)


def _worker_init(worker_id: int) -> None:
    """DataLoader workers: seed numpy/torch from the worker id (they draw nothing random; set for safety), and
    ignore SIGINT / SIGTERM. A Ctrl-C or a SIGTERM to the process group reaches the workers too; a worker that
    died of it would make torch raise "DataLoader worker exited unexpectedly" in the trainer, anywhere in a step,
    instead of letting the trainer finish its step and checkpoint. The trainer ends them when it stops (and torch's
    watchdog ends a worker whose trainer died)."""
    import signal

    import torch

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_IGN)

    s = stable_seed("siamese-worker", worker_id)
    np.random.seed(s)
    torch.manual_seed(s)


def make_loader(pairs: PairSet, batches: IterationBatches, workers: int, pin_memory: bool):
    """A DataLoader yielding (a, b, y) uint8/float tensors for each iteration's rows, from `workers` processes."""
    from torch.utils.data import DataLoader

    kw = {}
    if workers > 0:
        kw = {"prefetch_factor": 4, "worker_init_fn": _worker_init, "persistent_workers": False}
    return DataLoader(
        PairBatches(pairs), batch_size=None, sampler=batches, num_workers=workers, pin_memory=pin_memory, **kw
    )
