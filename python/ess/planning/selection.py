"""Scanning-position selection by greedy maximum coverage (thesis §3.3.4).

Each candidate (SPC) covers a set of model elements (visited 2D cells or visible 3D voxels),
given as an int64 array of element ids in [0, universe). The first SP is the start (``first``)
or the candidate covering most; then the candidate with the largest marginal gain is added,
up to ``max_sps`` SPs or until the gain falls below ``min_gain``. Greedy is within 1 - 1/e of
the optimum for maximum coverage; ``exact_max_coverage`` gives the optimum on small instances.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Selection:
    indices: list[int] = field(default_factory=list)  # chosen candidates, in selection order
    gains: list[int] = field(default_factory=list)  # marginal gain of each when chosen
    covered: int = 0  # elements covered by all chosen candidates
    coverage: float = 0.0  # covered / universe (0.0 for an empty universe)
    stopped: str = "exhausted"  # 'max_sps' | 'min_gain' | 'exhausted'


def _as_sets(sets: Sequence[np.ndarray], universe: int) -> list[np.ndarray]:
    """int64 arrays of unique ids in [0, universe); a ValueError names the bad candidate."""
    if universe < 0:
        raise ValueError(f"universe: expected >= 0 elements, got {universe}")
    out = []
    for i, s in enumerate(sets):
        a = np.asarray(s, dtype=np.int64).ravel()
        if a.size:
            # Duplicates would be counted twice in a gain, so normalise unsorted input.
            if a.size > 1 and not np.all(a[1:] > a[:-1]):
                a = np.unique(a)
            if a[0] < 0 or a[-1] >= universe:
                raise ValueError(f"sets[{i}]: element ids must lie in [0, {universe}), "
                                 f"got [{a[0]}, {a[-1]}]")
        out.append(a)
    return out


def _gain(s: np.ndarray, covered: np.ndarray) -> int:
    return int(s.size - np.count_nonzero(covered[s]))


def greedy_max_coverage(sets: Sequence[np.ndarray], universe: int, max_sps: int,
                        min_gain: int = 1, first: int | None = None,
                        lazy: bool = True) -> Selection:
    """Greedy maximum coverage with lazy (CELF) evaluation; ties go to the lowest index.

    ``first`` is always taken (it is where the robot stands), whatever its gain. ``lazy=False``
    re-evaluates every candidate each round (the reference CELF is tested against).
    """
    sets = _as_sets(sets, universe)
    n = len(sets)
    if max_sps < 0:
        raise ValueError(f"max_sps: expected >= 0, got {max_sps}")
    if first is not None and not 0 <= first < n:
        raise ValueError(f"first: expected a candidate index in [0, {n}), got {first}")
    covered = np.zeros(universe, dtype=bool)
    sel = Selection()

    def take(i: int, g: int) -> None:
        covered[sets[i]] = True
        sel.indices.append(i)
        sel.gains.append(g)
        sel.covered += g

    if first is not None and max_sps > 0:
        take(first, sets[first].size)
    remaining = [i for i in range(n) if i != first]
    # Heap of (-upper bound, index, round evaluated). Gains only shrink as coverage grows
    # (submodularity), so a stale value is an upper bound; a fresh top is the true maximum,
    # and the (bound, index) order makes the lowest index win ties as in plain greedy.
    heap = [(-sets[i].size, i, -1) for i in remaining]
    heapq.heapify(heap)
    while True:
        if len(sel.indices) >= max_sps:
            sel.stopped = "max_sps"
            break
        if not heap:
            sel.stopped = "exhausted"
            break
        rnd = len(sel.indices)
        if lazy:
            while True:
                neg, i, when = heap[0]
                if when == rnd:
                    break
                heapq.heapreplace(heap, (-_gain(sets[i], covered), i, rnd))
            best_g, best = -neg, i
        else:
            gains = [(_gain(sets[i], covered), -i) for _, i, _ in heap]
            best_g, neg_i = max(gains)
            best = -neg_i
        if best_g < min_gain:
            sel.stopped = "min_gain"
            break
        if lazy:
            heapq.heappop(heap)
        else:
            heap = [h for h in heap if h[1] != best]
        take(best, best_g)
    sel.coverage = sel.covered / universe if universe else 0.0
    return sel


def exact_max_coverage(sets: Sequence[np.ndarray], universe: int,
                       k: int) -> tuple[list[int], int]:
    """Optimal choice of k candidates (fewer if there are fewer) by an ILP (scipy milp).

    x_i ∈ {0, 1} per candidate, 0 ≤ y_e ≤ 1 per element, y_e ≤ Σ_{i∋e} x_i, Σ x_i = k,
    maximise Σ y_e. y may stay continuous: at an optimum y_e = min(1, Σ x_i) is integral.
    For tests and small instances only. Returns (sorted indices, covered count).
    """
    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import coo_matrix, hstack, identity

    sets = _as_sets(sets, universe)
    n, k = len(sets), min(k, len(sets))
    if k <= 0:
        return [], 0
    elems = np.unique(np.concatenate(sets)) if n else np.zeros(0, np.int64)
    m = elems.size
    rows = np.concatenate([np.searchsorted(elems, s) for s in sets])
    cols = np.concatenate([np.full(s.size, i) for i, s in enumerate(sets)])
    # Row e: y_e - Σ_{i∋e} x_i ≤ 0.
    a_x = coo_matrix((-np.ones(rows.size), (rows, cols)), shape=(m, n))
    a = hstack([a_x, identity(m)]).tocsr()
    card = np.concatenate([np.ones(n), np.zeros(m)])[None, :]
    res = milp(c=np.concatenate([np.zeros(n), -np.ones(m)]),
               constraints=[LinearConstraint(a, -np.inf, 0), LinearConstraint(card, k, k)],
               integrality=np.concatenate([np.ones(n), np.zeros(m)]),
               bounds=Bounds(0, 1))
    if not res.success:
        raise RuntimeError(f"exact_max_coverage: milp failed: {res.message}")
    chosen = sorted(int(i) for i in np.flatnonzero(res.x[:n] > 0.5))
    covered = np.unique(np.concatenate([sets[i] for i in chosen])).size
    return chosen, int(covered)
