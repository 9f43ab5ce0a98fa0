"""Greedy maximum coverage (§3.3.4) against plain greedy and the ILP optimum."""

import math

import numpy as np
import pytest
from ess.planning.selection import exact_max_coverage, greedy_max_coverage


def random_sets(rng, n, universe, lo=0, hi=None):
    hi = hi or universe // 2
    return [np.unique(rng.integers(0, universe, rng.integers(lo, hi + 1)))
            for _ in range(n)]


def clustered_sets(rng, n, universe):
    """Sets that overlap like real visibility: windows of a line with holes."""
    out = []
    for _ in range(n):
        a = int(rng.integers(0, universe))
        w = int(rng.integers(1, universe // 3))
        ids = np.arange(a, min(universe, a + w))
        out.append(ids[rng.random(ids.size) < 0.8])
    return out


def union_size(sets, idx):
    return np.unique(np.concatenate([sets[i] for i in idx] or [np.zeros(0, np.int64)])).size


@pytest.mark.parametrize("seed", range(30))
def test_greedy_within_bound_of_optimum(seed):
    rng = np.random.default_rng(seed)
    universe = int(rng.integers(20, 60))
    make = random_sets if seed % 2 else clustered_sets
    sets = make(rng, int(rng.integers(6, 14)), universe)
    k = int(rng.integers(2, 5))
    sel = greedy_max_coverage(sets, universe, k, min_gain=0)
    opt_idx, opt = exact_max_coverage(sets, universe, k)
    assert len(opt_idx) == k and union_size(sets, opt_idx) == opt
    assert sel.covered == union_size(sets, sel.indices) == sum(sel.gains)
    assert sel.covered <= opt
    assert sel.covered >= (1 - 1 / math.e) * opt


def test_greedy_usually_optimal():
    ratios = []
    for seed in range(30):
        rng = np.random.default_rng(100 + seed)
        sets = clustered_sets(rng, 10, 40)
        sel = greedy_max_coverage(sets, 40, 3, min_gain=0)
        ratios.append(sel.covered / exact_max_coverage(sets, 40, 3)[1])
    assert np.mean(np.isclose(ratios, 1.0)) >= 0.5
    assert min(ratios) >= 1 - 1 / math.e


def test_exact_beats_greedy_on_the_classic_trap():
    # Greedy takes the big middle set first; the two halves are optimal.
    sets = [np.arange(0, 6), np.arange(6, 12), np.arange(2, 9)]
    assert greedy_max_coverage(sets, 12, 2).covered == 10
    assert exact_max_coverage(sets, 12, 2) == ([0, 1], 12)


@pytest.mark.parametrize("seed", range(20))
def test_celf_equals_plain_greedy(seed):
    rng = np.random.default_rng(seed)
    universe = 500
    # Few distinct sizes -> many ties, which must go to the lowest index in both.
    sets = [np.unique(rng.integers(0, universe, int(s)))
            for s in rng.choice([5, 40, 120], size=80)]
    sets += [sets[3].copy(), sets[7].copy()]  # exact duplicates later in the list
    first = None if seed % 2 else int(rng.integers(0, len(sets)))
    a = greedy_max_coverage(sets, universe, 60, min_gain=1, first=first, lazy=True)
    b = greedy_max_coverage(sets, universe, 60, min_gain=1, first=first, lazy=False)
    assert (a.indices, a.gains, a.covered, a.stopped) == (b.indices, b.gains, b.covered, b.stopped)


def test_ties_lowest_index():
    sets = [np.array([0, 1]), np.array([2, 3]), np.array([0, 1])]
    assert greedy_max_coverage(sets, 4, 3).indices == [0, 1]


def test_first_is_respected_even_if_poor():
    sets = [np.arange(0, 50), np.array([60]), np.arange(40, 100)]
    sel = greedy_max_coverage(sets, 100, 3, first=1)
    assert sel.indices == [1, 2, 0]
    assert sel.gains == [1, 59, 40]
    best = greedy_max_coverage(sets, 100, 3, first=None)
    assert best.indices[0] == 2  # the "best" option: the largest set first


def test_first_taken_even_with_zero_gain():
    sets = [np.zeros(0, np.int64), np.arange(5)]
    sel = greedy_max_coverage(sets, 5, 5, min_gain=1, first=0)
    assert sel.indices == [0, 1] and sel.gains == [0, 5] and sel.stopped == "exhausted"


def test_stops_at_min_gain():
    sets = [np.arange(0, 50), np.arange(50, 60), np.arange(60, 63)]
    sel = greedy_max_coverage(sets, 100, 10, min_gain=5)
    assert sel.indices == [0, 1] and sel.stopped == "min_gain"
    assert sel.covered == 60 and sel.coverage == pytest.approx(0.6)


def test_stops_at_max_sps():
    sets = [np.array([i]) for i in range(10)]
    sel = greedy_max_coverage(sets, 10, 4)
    assert sel.indices == [0, 1, 2, 3] and sel.stopped == "max_sps"
    assert greedy_max_coverage(sets, 10, 0).stopped == "max_sps"


def test_max_sps_above_candidates_is_exhausted():
    sets = [np.array([0, 1]), np.array([2])]
    sel = greedy_max_coverage(sets, 3, 10)
    assert sel.indices == [0, 1] and sel.stopped == "exhausted" and sel.coverage == 1.0


def test_degenerate_inputs():
    empty = greedy_max_coverage([], 10, 5)
    assert empty.indices == [] and empty.stopped == "exhausted" and empty.coverage == 0.0
    nothing = [np.zeros(0, np.int64)] * 3
    assert greedy_max_coverage(nothing, 10, 5).stopped == "min_gain"
    all_zero = greedy_max_coverage(nothing, 10, 5, min_gain=0)
    assert all_zero.indices == [0, 1, 2] and all_zero.stopped == "exhausted"
    assert greedy_max_coverage(nothing, 0, 2, min_gain=0).coverage == 0.0
    assert exact_max_coverage(nothing, 10, 2)[1] == 0
    assert exact_max_coverage([np.array([1])], 10, 3) == ([0], 1)


def test_unsorted_duplicates_are_normalised():
    sel = greedy_max_coverage([np.array([3, 1, 3, 1])], 5, 1)
    assert sel.gains == [2]


def test_bad_input():
    with pytest.raises(ValueError, match=r"sets\[1\]"):
        greedy_max_coverage([np.array([0]), np.array([10])], 10, 2)
    with pytest.raises(ValueError, match="first"):
        greedy_max_coverage([np.array([0])], 10, 2, first=3)
    with pytest.raises(ValueError, match="max_sps"):
        greedy_max_coverage([np.array([0])], 10, -1)


def test_large_instance_is_fast():
    import time

    # 300 candidates of ~175k elements each (windows of a 1M-element model, 70 % seen).
    rng = np.random.default_rng(0)
    universe, w = 1_000_000, 250_000
    sets = []
    for c in rng.integers(0, universe - w, 300):
        sets.append(c + np.flatnonzero(rng.random(w) < 0.7))
    t = time.perf_counter()
    sel = greedy_max_coverage(sets, universe, 300, min_gain=100)
    assert time.perf_counter() - t < 10.0  # ~1-2 s on the 2-core machine; generous for CI
    assert sel.coverage > 0.9 and sel.stopped == "min_gain"
