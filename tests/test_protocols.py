"""Protocols: the pairs each judges, the revisit gap chosen from data, and the gap as camera path length."""

import numpy as np
import pytest

from synthloc import protocols
from synthloc.utils import SynthlocError


def loop_overlap(n: int, period: int, width: float) -> np.ndarray:
    """Overlap of a camera circling `n / period` times: high for frames close on the loop, low elsewhere."""
    phase = 2 * np.pi * np.arange(n) / period
    d = np.abs(np.angle(np.exp(1j * (phase[:, None] - phase[None, :]))))
    return np.exp(-((d / width) ** 2))


def test_the_revisit_mask_drops_exactly_the_pairs_within_the_gap():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.choice([0.1, 0.25, 1.0], size=60))  # strided, uneven
    i, j = protocols.pair_index(len(t))
    m = protocols.pair_mask("revisit", i, j, t, 2.0)
    brute = np.array([abs(t[b] - t[a]) > 2.0 + protocols.TIME_EPS for a, b in zip(i, j)])  # exactly 2 s: within
    assert np.array_equal(m, brute) and 0 < m.sum() < len(m)
    assert np.array_equal(protocols.pair_mask("all_pairs", i, j, t, 2.0), (j - i) >= 2)
    with pytest.raises(SynthlocError, match="unknown evaluation protocol"):
        protocols.pair_mask("loops", i, j, t, 1.0)


def test_the_gap_is_where_the_lag_positive_rate_falls_below_the_overall_rate():
    n, period = 120, 40
    O = loop_overlap(n, period, width=0.6)
    t = np.arange(n) / 3.0
    r = protocols.revisit_gap(O, t, 0.3)
    rates = protocols.lag_rates(O, t, 0.3).set_index("lag")["rate"]
    k = r["gap_frames"]
    assert rates[k] < r["overall_rate"] <= rates[k - 1]  # the first lag below the overall rate
    assert r["gap_s"] == pytest.approx(k / 3.0)
    assert 2 <= k < period // 2  # the camera leaves its place within half a loop


def test_choose_gap_takes_the_median_and_refuses_sequences_that_never_leave():
    t = np.arange(90) / 3.0
    seqs = {f"s{k}": (loop_overlap(90, p, 0.6), t) for k, p in enumerate((20, 30, 60))}
    gap, table = protocols.choose_gap(seqs, 0.3)
    assert gap == pytest.approx(np.median(table["gap_s"])) and len(table) == 3
    with pytest.raises(SynthlocError, match="eval.revisit_gap_s"):
        protocols.choose_gap({"static": (np.ones((20, 20)), np.arange(20.0))}, 0.3)


def test_timestamps_are_checked():
    with pytest.raises(SynthlocError, match="increase strictly"):
        protocols.revisit_gap(np.eye(3), np.array([0.0, 1.0, 1.0]), 0.3)


def test_path_length_of_the_gap():
    t = np.arange(100) / 10.0
    p = np.c_[0.5 * t, np.zeros(100), np.zeros(100)]  # 0.5 m/s
    assert protocols.path_length(p, t, 2.0) == pytest.approx(1.0)
