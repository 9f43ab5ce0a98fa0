"""Order of the SPs (§3.3.5): greedy, 2-opt/Or-opt and Held–Karp against brute force."""

import itertools

import numpy as np
import pytest
from ess.planning.ordering import (
    exact_path,
    greedy_path,
    heuristic_path,
    improve_path,
    order_positions,
    path_length,
)


def euclidean(rng, n):
    p = rng.random((n, 2)) * 50.0
    return np.linalg.norm(p[:, None] - p[None], axis=-1)


def grid_like(rng, n):
    """SPs on lattice points with 8-connected (octile) distances, as Dijkstra on a grid gives."""
    cells = rng.choice(20 * 20, n, replace=False)
    p = np.stack([cells % 20, cells // 20], axis=1).astype(float)
    dx, dy = np.abs(p[:, None] - p[None]).transpose(2, 0, 1)
    return np.maximum(dx, dy) + (np.sqrt(2) - 1) * np.minimum(dx, dy)


def brute_force(dist, start):
    rest = [i for i in range(len(dist)) if i != start]
    return min(path_length(dist, [start, *p]) for p in itertools.permutations(rest))


@pytest.mark.parametrize("seed", range(24))
def test_exact_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    n = 1 + seed % 8
    dist = (euclidean if seed % 2 else grid_like)(rng, n)
    start = int(rng.integers(0, n))
    order = exact_path(dist, start)
    assert order[0] == start and sorted(order) == list(range(n))
    assert path_length(dist, order) == pytest.approx(brute_force(dist, start))


def test_exact_on_non_metric_matrix():
    rng = np.random.default_rng(7)
    a = rng.random((7, 7)) * 10
    dist = a + a.T
    assert path_length(dist, exact_path(dist, 3)) == pytest.approx(brute_force(dist, 3))


@pytest.mark.parametrize("make", [euclidean, grid_like])
def test_improve_close_to_exact_on_nine_points(make):
    rng = np.random.default_rng(1)
    gaps, multi_gaps = [], []
    for _ in range(100):
        dist = make(rng, 9)
        start = int(rng.integers(0, 9))
        g = greedy_path(dist, start)
        imp = improve_path(dist, g)
        multi = heuristic_path(dist, start)
        for o in (imp, multi):
            assert o[0] == start and sorted(o) == list(range(9))
        lg, li, lm = (path_length(dist, o) for o in (g, imp, multi))
        le = path_length(dist, exact_path(dist, start))
        assert le - 1e-9 <= lm <= li + 1e-9 <= lg + 2e-9
        gaps.append(li / le - 1)
        multi_gaps.append(lm / le - 1)
    # One local search: ~0.4 % mean gap, a few instances above 5 %; with restarts (what
    # order_positions uses above 10 SPs) every instance is within 5 %.
    assert np.mean(gaps) < 0.01 and np.mean(np.array(gaps) > 0.05) <= 0.05
    assert max(multi_gaps) < 0.05 and np.mean(multi_gaps) < 0.002


def test_greedy_is_nearest_neighbour():
    x = np.array([0.0, 1.0, 3.0, -2.5])  # nearest from 0 is 1, then 3, then -2.5
    dist = np.abs(x[:, None] - x[None])
    assert greedy_path(dist, 0) == [0, 1, 2, 3]
    # Greedy goes right first (1 + 2 + 5.5 = 8.5); going left first is shorter (2.5 + 5.5).
    assert path_length(dist, improve_path(dist, [0, 1, 2, 3])) == pytest.approx(8.0)
    assert improve_path(dist, [0, 1, 2, 3]) == [0, 3, 1, 2]


def test_ties_go_to_lowest_index():
    dist = np.ones((4, 4)) - np.eye(4)
    assert greedy_path(dist, 2) == [2, 0, 1, 3]


def test_order_positions_small_and_large():
    rng = np.random.default_rng(3)
    for n in (1, 2, 6, 10, 11, 40):
        dist = euclidean(rng, n)
        o = order_positions(dist, 0)
        assert o.order[0] == 0 and sorted(o.order) == list(range(n))
        assert o.greedy_order == greedy_path(dist, 0)
        assert o.length == pytest.approx(path_length(dist, o.order))
        assert o.greedy_length == pytest.approx(path_length(dist, o.greedy_order))
        assert o.length <= o.greedy_length + 1e-9
        if n <= 10:
            assert o.length == pytest.approx(path_length(dist, exact_path(dist, 0)))


def test_large_improve_is_quick():
    import time

    dist = euclidean(np.random.default_rng(5), 200)
    t = time.perf_counter()
    o = order_positions(dist, 0)
    assert time.perf_counter() - t < 20.0
    assert o.length < 0.95 * o.greedy_length  # nearest neighbour leaves ~20 % on the table


def test_unreachable_positions_are_named():
    dist = np.array([[0, 1, np.inf, 2],
                     [1, 0, np.inf, 1],
                     [np.inf, np.inf, 0, np.inf],
                     [2, 1, np.inf, 0]], dtype=float)
    for f in (greedy_path, exact_path, order_positions):
        with pytest.raises(ValueError, match=r"SPs \[2\]"):
            f(dist, 0)
    with pytest.raises(ValueError, match=r"\[0, 1, 3\]"):
        order_positions(dist, 2)


def test_bad_matrices():
    with pytest.raises(ValueError, match="square"):
        greedy_path(np.zeros((2, 3)), 0)
    with pytest.raises(ValueError, match="start"):
        greedy_path(np.zeros((2, 2)), 5)
    with pytest.raises(ValueError, match="symmetric"):
        greedy_path(np.array([[0.0, 1.0], [2.0, 0.0]]), 0)
    with pytest.raises(ValueError, match="too many"):
        exact_path(np.zeros((14, 14)), 0)
