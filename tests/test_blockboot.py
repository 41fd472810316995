"""Moving-block bootstrap over frames: exactness of every weighted metric against the expanded pair (and query)
list, the resampling itself, lag-balanced pair weights, coverage on correlated simulated sequences (where a pair
bootstrap fails), null and oracle scores, paired differences and the joint model's weighted balanced sample."""

from __future__ import annotations

import time

import numpy as np
import pytest
from sklearn.metrics import average_precision_score, roc_auc_score

from synthloc import blockboot as bb
from synthloc import metrics as ev
from synthloc.pairs import pair_index
from synthloc.utils import SynthlocError


# -- a correlated sequence: a camera going round a loop, its descriptors' errors smooth in time -------------------
def ar1(g, shape, rho):
    """Stationary unit-variance AR(1) along axis 1."""
    e = g.normal(size=shape)
    x = np.empty_like(e)
    x[:, 0] = e[:, 0]
    for t in range(1, shape[1]):
        x[:, t] = rho * x[:, t - 1] + np.sqrt(1 - rho**2) * e[:, t]
    return x


def simulate(g, R, n, rho=0.8, sigma=0.5, loops=3, width=0.6):
    """R sequences of n frames: angle on a loop with AR(1) speed, overlap 1 - |angle difference| / width, score
    minus the distance between descriptors = position + sigma x AR(1) error. Returns scores, labels (O >= 0.3),
    overlap, i, j; arrays (R, n_pairs)."""
    v = 1 + 0.5 * ar1(g, (R, n), rho)
    theta = g.uniform(0, 2 * np.pi, (R, 1)) + np.cumsum(v, axis=1) * (2 * np.pi * loops / n)
    d = np.stack([np.cos(theta), np.sin(theta)], -1) + sigma * ar1(g, (R, n, 2), rho)
    i, j = pair_index(n)
    O = np.clip(1 - np.abs(np.angle(np.exp(1j * (theta[:, i] - theta[:, j])))) / width, 0, 1)
    return -np.linalg.norm(d[:, i] - d[:, j], axis=-1), O >= 0.3, O, i, j


def expanded_f1(s, y, t):
    pred = s >= t
    return 2 * (pred & y).sum() / (pred.sum() + y.sum())


# -- exactness ---------------------------------------------------------------------------------------------------
def small_case(seed=3, n=12):
    g = np.random.default_rng(seed)
    i, j = pair_index(n, 1)
    s = np.round(g.normal(size=len(i)), 1)  # rounded: ties
    y = g.random(len(i)) < 0.35
    return s, y, i, j


def test_weighted_metrics_equal_the_expanded_pair_list():
    s, y, i, j = small_case()
    t = np.linspace(s.min(), s.max(), 9)
    M = bb.block_multiplicities(12, 3, 8, np.random.default_rng(5))
    W = bb.pair_weights(M, i, j)
    c = bb.Ranked.of(s, y).counts(W)
    ap, auc, best, best_all, f1_fix = c.average_precision(), c.roc_auc(), c.best_f1(t), c.best_f1(), c.f1_at([0.2])
    checked = 0
    for b in range(len(W)):
        w = W[b].astype(int)
        assert (w == W[b]).all() and (w > 1).any()  # integer weights, some pairs repeated
        se, ye = np.repeat(s, w), np.repeat(y, w)
        if not (ye.any() and (~ye).any()):
            assert np.isnan(ap[b]) or not (~ye).any()
            continue
        checked += 1
        assert ap[b] == pytest.approx(average_precision_score(ye, se), abs=1e-12)
        assert auc[b] == pytest.approx(roc_auc_score(ye, se), abs=1e-12)
        assert best[b] == pytest.approx(max(expanded_f1(se, ye, x) for x in t), abs=1e-12)
        assert best_all[b] == pytest.approx(max(expanded_f1(se, ye, x) for x in np.unique(se)), abs=1e-12)
        assert f1_fix[b, 0] == pytest.approx(expanded_f1(se, ye, 0.2), abs=1e-12)
    assert checked >= 6
    # all weights 1: evaluate's own metrics
    one = bb.Ranked.of(s, y).counts(np.ones((1, len(s))))
    assert one.average_precision()[0] == pytest.approx(ev.average_precision(s, y))
    assert one.best_f1(t)[0] == pytest.approx(ev.best_f1(ev.pr_at(s, y, t))["f1"])
    # lag-balanced (non-integer) weights: scikit-learn's sample weights
    Wl = bb.lag_balanced_weights(bb.block_starts(12, 3, 8, np.random.default_rng(5)), M, 3, i, j)
    cl = bb.Ranked.of(s, y).counts(Wl)
    for b in range(len(Wl)):
        if (Wl[b] * y).sum() > 0 and (Wl[b] * ~y).sum() > 0:
            assert cl.average_precision()[b] == pytest.approx(average_precision_score(y, s, sample_weight=Wl[b]))
            assert cl.roc_auc()[b] == pytest.approx(roc_auc_score(y, s, sample_weight=Wl[b]))


def test_frame_bootstrap_replicates_and_chunks():
    s, y, i, j = small_case(seed=8)
    t = np.linspace(s.min(), s.max(), 9)
    one = bb.FrameBootstrap(12, 3, 40, seed=2, min_blocks=1, lag_balanced=False)
    many = bb.FrameBootstrap(12, 3, 40, seed=2, min_blocks=1, lag_balanced=False, chunk_bytes=8 * len(s) * 3)
    assert len(list(many.chunks(len(s)))) == 14
    a, b = one.pair_metrics(s, y, i, j, t, 0.2), many.pair_metrics(s, y, i, j, t, 0.2)
    for m in ("best_f1", "average_precision", "roc_auc", "f1_at_threshold"):
        np.testing.assert_array_equal(a[m].replicates, b[m].replicates)
        assert a[m].low <= a[m].high
    np.testing.assert_array_equal(one.M, bb.block_multiplicities(12, 3, 40, np.random.default_rng(2)))
    W = bb.pair_weights(one.M, i, j)
    k = 7
    se, ye = np.repeat(s, W[k].astype(int)), np.repeat(y, W[k].astype(int))
    assert a["average_precision"].replicates[k] == pytest.approx(average_precision_score(ye, se))
    assert a["average_precision"].point == pytest.approx(average_precision_score(y, s))
    assert a["roc_auc"].point == pytest.approx(roc_auc_score(y, s))
    with pytest.raises(ValueError, match="0 <= i < j"):
        one.pair_metrics(s, y, j, i)


def test_causal_recall_equals_the_expanded_queries():
    n, gap, ns = 12, 0.15, (1, 2, 3)
    g = np.random.default_rng(11)
    ts = np.cumsum(g.uniform(0.05, 0.15, n))
    S = g.normal(size=(n, n))
    S = S + S.T
    O = g.uniform(0, 0.6, (n, n))
    O = np.maximum(O, O.T)
    fb = bb.FrameBootstrap(n, 3, 30, seed=4, min_blocks=1)
    r = fb.recall_at_n(S, O, ns, 0.3, timestamps=ts, gap=gap)
    assert 0 < r["n_queries"] < n
    for b in range(30):
        queries = np.repeat(np.arange(n), fb.M[b])
        hits = {k: [] for k in ns}
        for q in queries:
            gallery = [x for x in range(n) if ts[q] - ts[x] > gap]
            if not any(O[q, x] >= 0.3 for x in gallery):
                continue  # no positive older frame: excluded
            ranked = sorted(gallery, key=lambda x: (-S[q, x], x))
            for k in ns:
                hits[k].append(any(O[q, x] >= 0.3 for x in ranked[:k]))
        for k in ns:
            want = np.mean(hits[k]) if hits[k] else np.nan
            np.testing.assert_allclose(r[f"recall_at_{k}"].replicates[b], want, atol=1e-12)
    # the all-pairs variant with an exclusion window: evaluate.recall_at_n as the point estimate
    w = fb.recall_at_n(S, O, ns, 0.3, window=2)
    want = ev.recall_at_n(S, O, ns, 2, 0.3)
    assert w["n_queries"] == want["n_queries"]
    for k in ns:
        assert w[f"recall_at_{k}"].point == pytest.approx(want[f"recall_at_{k}"])
    with pytest.raises(ValueError, match="either gap"):
        fb.recall_at_n(S, O, ns, 0.3)


# -- resampling --------------------------------------------------------------------------------------------------
def test_multiplicities_are_moving_blocks():
    n, L, B = 60, 5, 20_000
    M = bb.block_multiplicities(n, L, B, np.random.default_rng(0))
    assert M.shape == (B, n) and (M.sum(axis=1) == n).all()
    for row in M[:200]:  # the drawn frames are runs of L consecutive frames (n = 12 L: none truncated)
        on = np.r_[0, (row > 0).astype(int), 0]
        run_starts, run_ends = np.flatnonzero(np.diff(on) == 1), np.flatnonzero(np.diff(on) == -1)
        assert (run_ends - run_starts >= L).all()
    mean = M.mean(axis=0)
    assert mean[L:-L] == pytest.approx(np.full(n - 2 * L, n / (n - L + 1)), abs=0.03)
    assert np.abs(mean[L:-L] - 1).max() < 0.1
    assert mean[0] < 0.3 and mean[-1] < 0.3  # the moving-block bootstrap's known thin edges
    assert bb.n_blocks(125, 10) == 13 and bb.block_starts(125, 10, 3, 0).shape == (3, 13)
    assert (bb.block_multiplicities(125, 10, 50, 1).sum(axis=1) == 125).all()  # the last block truncated
    with pytest.raises(ValueError, match="block length"):
        bb.block_multiplicities(10, 11, 2, 0)


def test_fewer_than_eight_blocks_give_no_interval():
    assert bb.can_bootstrap(120, 15) and bb.can_bootstrap(120, 15).reason == ""
    no = bb.can_bootstrap(120, 16)
    assert not no and "7.5 < 8 blocks" in no.reason
    s, y, _, i, j = simulate(np.random.default_rng(1), 1, 40)
    fb = bb.FrameBootstrap(40, 6, 100, seed=0)
    e = fb.pair_metrics(s[0], y[0], i, j, t_fixed=-0.5)
    for est in e.values():
        assert np.isfinite(est.point) and np.isnan(est.low) and np.isnan(est.high) and "< 8 blocks" in est.reason
    assert est.as_row("x") == {"x": est.point, "x_ci_low": est.low, "x_ci_high": est.high, "x_ci_note": est.reason}
    r = fb.recall_at_n(np.zeros((40, 40)), np.ones((40, 40)), [1], 0.3, gap=3)
    assert np.isnan(r["recall_at_1"].low) and "< 8 blocks" in r["recall_at_1"].reason
    d = fb.difference(e["average_precision"], e["roc_auc"])
    assert np.isnan(d["low"]) and not d["excludes_zero"]
    nopos = bb.FrameBootstrap(40, 2, 50, seed=0).pair_metrics(s[0], np.zeros_like(y[0]), i, j)
    assert np.isnan(nopos["average_precision"].point) and nopos["average_precision"].reason == "no positive pair"


def test_block_length_from_timestamps():
    g = np.random.default_rng(0)
    ts = 100 + np.arange(300) / 30 + g.uniform(-0.002, 0.002, 300)
    assert bb.block_length_frames(ts, 0.5) == 15
    assert bb.block_length_frames(ts, 0.001) == 1
    fb = bb.FrameBootstrap.from_timestamps(ts, 1.0, 10, seed=0)
    assert fb.block_len == 30 and fb.M.shape == (10, 300)
    with pytest.raises(SynthlocError, match="increasing timestamps"):
        bb.block_length_frames(ts[::-1], 0.5)


def test_lag_balanced_weights_count_within_blocks_and_keep_lags():
    n, L = 23, 4
    starts = bb.block_starts(n, L, 20, np.random.default_rng(3))
    i, j = pair_index(n, 1)
    c = bb.within_block_counts(starts, n, L, i, j)
    for b in range(20):  # the resampled sequence, position by position
        frames = (starts[b][:, None] + np.arange(L)).ravel()[:n]
        block = np.arange(n) // L
        want = np.zeros(len(i))
        for p in range(n):
            for q in range(n):
                if block[p] == block[q] and frames[p] < frames[q]:
                    want[(i == frames[p]) & (j == frames[q])] += 1
        np.testing.assert_array_equal(c[b], want)
    # plain m_i m_j doubles the near pairs; the lag-balanced weights are flat across lags
    n, L, B = 120, 10, 2000
    fb = bb.FrameBootstrap(n, L, B, seed=0)
    i, j = pair_index(n, 1)
    keep = (i >= L) & (j < n - L) & (np.isin(j - i, (1, 2, 5, 9)) | (j - i > 3 * L) & (j - i <= 3 * L + 10))
    i, j = i[keep], j[keep]
    Wl, Wp = fb.weights(i, j), bb.pair_weights(fb.M, i, j)
    far = Wl[:, j - i > 3 * L].mean()
    for d in (1, 2, 5, 9):
        assert Wl[:, j - i == d].mean() == pytest.approx(far, rel=0.03)
        assert Wp[:, j - i == d].mean() > far * (1 + 0.5 * (L - d) / L)  # ~1.9x at lag 1


# -- coverage ----------------------------------------------------------------------------------------------------
def test_block_intervals_cover_where_pair_intervals_do_not():
    t0 = time.perf_counter()
    n, L, B, R, tf = 120, 10, 200, 200, -0.5  # rho 0.8: integrated autocorrelation time (1 + rho) / (1 - rho) = 9
    g = np.random.default_rng(2016)
    s50, y50, _, i, j = simulate(g, 50, n)  # the truth: 50x the frames of one run
    c = bb.Ranked.of(s50.ravel(), y50.ravel()).counts(np.ones((1, y50.size)))
    truth = np.array([c.average_precision()[0], c.f1_at([tf])[0, 0]])
    S, Y, _, _, _ = simulate(g, R, n)
    npair = len(i)
    block, pair = np.zeros(2), np.zeros(2)
    for r in range(R):
        rk = bb.Ranked.of(S[r], Y[r])
        fb = bb.FrameBootstrap(n, L, B, seed=r)
        flat = (g.integers(0, npair, (B, npair)) + (np.arange(B) * npair)[:, None]).ravel()
        Wpair = np.bincount(flat, minlength=B * npair).reshape(B, npair)
        for cover, W in ((block, fb.weights(i, j)), (pair, Wpair)):
            cc = rk.counts(W)
            for m, reps in enumerate((cc.average_precision(), cc.f1_at([tf])[:, 0])):
                lo, hi = bb.percentile_interval(reps, 0.95)
                cover[m] += lo <= truth[m] <= hi
    block, pair = block / R, pair / R
    elapsed = time.perf_counter() - t0
    print(f"coverage AP / F1: block {block}, pair {pair}; {elapsed:.1f} s")
    assert (pair < 0.8).all()
    assert ((0.88 <= block) & (block <= 0.99)).all()
    assert elapsed < 120  # a guard against a pathological slowdown only (tests check correctness, not speed)


# -- null, oracle, differences -----------------------------------------------------------------------------------
def test_random_scores_cover_the_null():
    misses_ap = misses_auc = 0
    for seed in range(10):
        g = np.random.default_rng(100 + seed)
        _, y, _, i, j = simulate(g, 1, 120)
        s = g.random(len(i))
        e = bb.FrameBootstrap(120, 10, 200, seed=seed).pair_metrics(s, y[0], i, j)
        p = y[0].mean()
        misses_ap += not e["average_precision"].low <= p <= e["average_precision"].high
        misses_auc += not e["roc_auc"].low <= 0.5 <= e["roc_auc"].high
    assert misses_ap <= 1 and misses_auc <= 1


def test_oracle_and_paired_differences():
    g = np.random.default_rng(7)
    _, y, O, i, j = simulate(g, 1, 120)
    y, O = y[0], O[0]
    fb = bb.FrameBootstrap(120, 10, 200, seed=1)
    every = fb.pair_metrics(O, y, i, j)  # thresholds at every distinct score
    assert every["best_f1"].point == 1.0 and (every["best_f1"].replicates == 1.0).all()
    assert every["best_f1"].low == every["best_f1"].high == 1.0
    assert every["average_precision"].point == 1.0 and every["roc_auc"].point == 1.0
    grid = fb.pair_metrics(O, y, i, j, t_grid=ev.thresholds(O, 100))
    assert grid["best_f1"].point >= 0.99
    rand = fb.pair_metrics(g.random(len(i)), y, i, j)
    for m in ("best_f1", "average_precision", "roc_auc"):
        same = fb.difference(grid[m], grid[m])
        assert same == {
            "diff": 0.0,
            "low": 0.0,
            "high": 0.0,
            "low_mc": 0.0,
            "high_mc": 0.0,
            "excludes_zero": False,
            "decided": False,
        }
        d = bb.paired_difference(every[m].point, every[m].replicates, rand[m].point, rand[m].replicates, 0.95)
        assert d["excludes_zero"] and d["low"] > 0 and d["diff"] == pytest.approx(every[m].point - rand[m].point)
    with pytest.raises(ValueError, match="same draws"):
        bb.paired_difference(0, np.zeros(3), 0, np.zeros(4))


def test_weighted_pair_sample_follows_the_weights():
    n = 60
    i, j = pair_index(n)
    _, y, _, _, _ = simulate(np.random.default_rng(3), 1, n)
    y = y[0]
    fb = bb.FrameBootstrap(n, 5, 3, seed=0)
    w = fb.weights(i, j)[0]
    idx = bb.weighted_pair_sample(w, 200_001, y, np.random.default_rng(1))
    assert len(idx) == 200_001 and y[idx[:100_000]].all() and not y[idx[100_000:]].any()
    for half, mask in ((idx[:100_000], y), (idx[100_000:], ~y)):
        freq = np.bincount(half, minlength=len(w)) / len(half)
        p = np.where(mask, w, 0) / w[mask].sum()
        assert np.abs(freq - p).max() < 5 * np.sqrt(p.max() / len(half))
        assert (freq[p == 0] == 0).all()  # frames the replicate left out are never drawn
    with pytest.raises(SynthlocError, match="weight 0"):
        bb.weighted_pair_sample(np.where(y, 0.0, w), 10, y, 0)


def test_speed_of_ten_methods_and_four_metrics():
    n = 120  # 7,140 pairs
    i, j = pair_index(n)
    g = np.random.default_rng(0)
    y = g.random(len(i)) < 0.2
    scores = [g.normal(size=len(i)) + y for _ in range(10)]
    fb = bb.FrameBootstrap(n, 10, 200, seed=0)
    assert all((r.stop - r.start) * len(i) * 8 <= bb.CHUNK_BYTES for r in fb.chunks(len(i)))
    t0 = time.perf_counter()
    for s in scores:
        fb.pair_metrics(s, y, i, j, t_grid=ev.thresholds(s, 100), t_fixed=0.5)
    elapsed = time.perf_counter() - t0
    print(f"10 methods x 4 metrics x 200 replicates x {len(i)} pairs: {elapsed:.2f} s")
    assert elapsed < 60  # a guard against a pathological slowdown only


def test_bound_mc_error_matches_the_spread_of_bounds_over_bootstrap_seeds():
    """Planted: replicates are N(0, 0.05) draws, as a bootstrap's would be. The spread of the 2.5 % and 97.5 %
    bounds over 400 independent 'seeds' of B = 200 replicates is the Monte Carlo error the estimate must find
    from a single seed's replicates (within 35 %), and it halves when B is four times larger."""
    from synthloc.blockboot import bound_mc_error, percentile_interval

    rng = np.random.default_rng(3)
    sd = 0.05
    for B in (200, 800):
        draws = rng.normal(0, sd, size=(400, B))
        bounds = np.array([percentile_interval(r) for r in draws])
        true_se = bounds.std(axis=0)
        est = np.array([bound_mc_error(r) for r in draws[:50]]).mean(axis=0)
        assert np.all(np.abs(est / true_se - 1) < 0.35), (B, est, true_se)
    assert np.isnan(bound_mc_error(rng.normal(size=10))).all()  # too few replicates to say


def test_a_bound_inside_its_monte_carlo_error_is_not_decided():
    from synthloc.blockboot import decided, paired_difference

    assert decided(0.05, 0.2, 0.01, 0.01)
    assert not decided(0.0002, 0.2, 0.01, 0.01)  # clears 0, but another seed could put it below
    assert decided(-0.3, -0.05, 0.01, 0.01)
    assert not decided(np.nan, 0.2, 0.01, 0.01)
    rng = np.random.default_rng(0)
    a = rng.normal(0.01, 0.05, 200)  # a difference of 0.01 with a replicate sd of 0.05: the interval covers 0
    d = paired_difference(0.01, a, 0.0, np.zeros(200))
    assert d["low_mc"] > 0.003 and not d["decided"]
    big = paired_difference(0.5, a + 0.49, 0.0, np.zeros(200))
    assert big["excludes_zero"] and big["decided"]
