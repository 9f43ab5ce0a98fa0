"""Order of the scanning positions: a minimum-cost Hamiltonian path from the start (§3.3.5).

Input is the symmetric (n, n) matrix of path lengths between SPs (Dijkstra on the inflated
grid, metres; inf = no path). The path starts at ``start`` and ends anywhere (no return).
The thesis' order is greedy nearest-unvisited; we improve it by 2-opt and Or-opt and report
both, and solve small plans exactly by Held–Karp. Which of the two the robot drives is a
choice (`planner.order`): the improved one by default, the greedy one to replay the thesis.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

EXACT_MAX_N = 13  # Held–Karp is O(2^n n^2) time, O(2^n n) memory: ~0.1 s at 13
AUTO_EXACT_N = 10  # order_positions solves exactly up to here (~0.01 s)


ORDERS = ("improved", "greedy")  # the choices of planner.order


@dataclass
class Ordering:
    order: list[int]  # the visiting order used (order[0] == start): improved or greedy
    greedy_order: list[int]  # the thesis' greedy nearest-neighbour order
    length: float  # path length of order (units of dist)
    greedy_length: float
    improved_length: float | None = None  # the improved order's length (None: not computed)
    used: str = "improved"  # which of ORDERS `order` is


def _check(dist: np.ndarray, start: int) -> np.ndarray:
    d = np.asarray(dist, dtype=np.float64)
    if d.ndim != 2 or d.shape[0] != d.shape[1] or d.shape[0] == 0:
        raise ValueError(f"dist: expected a non-empty square (n, n) matrix, got {d.shape}")
    n = d.shape[0]
    if not 0 <= start < n:
        raise ValueError(f"start: expected an index in [0, {n}), got {start}")
    if np.isnan(d).any() or (d < 0).any():
        raise ValueError("dist: expected non-negative path lengths (no NaN)")
    if not np.allclose(d, d.T, rtol=1e-9, atol=1e-9):
        raise ValueError("dist: expected a symmetric matrix (2-opt reverses segments)")
    off = ~np.eye(n, dtype=bool)
    if np.isinf(d[off]).any():
        # One grid's reachability is an equivalence, so name those cut off from the start;
        # else (an inconsistent matrix) name the pairs.
        cut = [j for j in range(n) if j != start and np.isinf(d[start, j])]
        if not cut:
            cut = [(int(i), int(j)) for i, j in zip(*np.nonzero(np.isinf(d) & off)) if i < j]
        raise ValueError(f"no path from SP {start} (start) to SPs {cut}" if
                         isinstance(cut[0], int) else f"no path between SP pairs {cut}")
    d = d.copy()
    np.fill_diagonal(d, 0.0)
    return d


def path_length(dist: np.ndarray, order: Sequence[int]) -> float:
    """Sum of dist between consecutive positions of order."""
    o = np.asarray(order, dtype=np.int64)
    return float(np.asarray(dist)[o[:-1], o[1:]].sum()) if o.size > 1 else 0.0


def greedy_path(dist: np.ndarray, start: int) -> list[int]:
    """The thesis' rule: from the start, always to the nearest unvisited (lowest index on ties)."""
    d = _check(dist, start)
    n = d.shape[0]
    visited = np.zeros(n, dtype=bool)
    order, cur = [start], start
    visited[start] = True
    for _ in range(n - 1):
        row = np.where(visited, np.inf, d[cur])
        cur = int(np.argmin(row))  # argmin returns the first minimum
        visited[cur] = True
        order.append(cur)
    return order


def improve_path(dist: np.ndarray, order: Sequence[int]) -> list[int]:
    """2-opt and Or-opt (segments of 1–3, either direction) until no move improves.

    The first node stays first; the end is free. A dummy node at zero distance from all is
    appended, so the free end becomes a fixed one and every move has the same delta formula.
    """
    order = [int(i) for i in order]
    n = len(order)
    if n < 3:
        return order
    d0 = _check(dist, order[0])
    big_n = d0.shape[0]
    if len(set(order)) != n or min(order) < 0 or max(order) >= big_n:
        raise ValueError(f"order: expected distinct positions in [0, {big_n}), got {order}")
    d = np.zeros((big_n + 1, big_n + 1))
    d[:big_n, :big_n] = d0
    o = np.array(order + [big_n], dtype=np.int64)
    eps = 1e-9 * max(1.0, float(d0.max()))  # ignore float noise, so the loop ends
    improved = True
    while improved:
        improved = False
        # 2-opt: reverse o[i..j], 1 <= i < j <= n-1 (the dummy at index n stays last).
        for i in range(1, n - 1):
            j = np.arange(i + 1, n)
            delta = (d[o[i - 1], o[j]] + d[o[i], o[j + 1]]
                     - d[o[i - 1], o[i]] - d[o[j], o[j + 1]])
            b = int(np.argmin(delta))
            if delta[b] < -eps:
                o[i:j[b] + 1] = o[i:j[b] + 1][::-1].copy()
                improved = True
        # Or-opt: move o[i:i+L] between r[k] and r[k+1] of the rest r, maybe reversed.
        for seg_len in (1, 2, 3):
            i = 1
            while i + seg_len <= n:
                seg = o[i:i + seg_len]
                a, b = o[i - 1], o[i + seg_len]
                removed = d[a, seg[0]] + d[seg[-1], b] - d[a, b]
                r = np.concatenate([o[:i], o[i + seg_len:]])
                p, q = r[:-1], r[1:]
                fwd = d[p, seg[0]] + d[seg[-1], q] - d[p, q]
                rev = d[p, seg[-1]] + d[seg[0], q] - d[p, q]
                fwd[i - 1] = np.inf  # the segment's own place, unchanged
                best = np.minimum(fwd, rev)
                k = int(np.argmin(best))
                if best[k] - removed < -eps:
                    s = seg if fwd[k] <= rev[k] else seg[::-1]
                    o = np.concatenate([r[:k + 1], s, r[k + 1:]])
                    improved = True
                i += 1
    return [int(x) for x in o[:-1]]


def exact_path(dist: np.ndarray, start: int) -> list[int]:
    """Minimum-length Hamiltonian path from start by Held–Karp DP (n <= EXACT_MAX_N)."""
    d = _check(dist, start)
    n = d.shape[0]
    if n > EXACT_MAX_N:
        raise ValueError(f"exact_path: n = {n} > {EXACT_MAX_N} positions is too many")
    # Relabel so the start is node 0; masks then range over the other n-1 nodes (bit j-1).
    perm = [start] + [i for i in range(n) if i != start]
    d = d[np.ix_(perm, perm)]
    m = n - 1
    full = (1 << m) - 1
    cost = np.full((1 << m, m), np.inf)  # cost[S, j]: from start through S, ending at j+1
    parent = np.full((1 << m, m), -1, dtype=np.int64)
    for j in range(m):
        cost[1 << j, j] = d[0, j + 1]
    inner = d[1:, 1:]
    for mask in range(1, full):  # increasing masks: every subset before its supersets
        c = cost[mask]
        via = c[:, None] + inner  # via[j, k]: extend the path ending at j by k
        best_j = np.argmin(via, axis=0)
        ks = np.flatnonzero(((mask >> np.arange(m)) & 1) == 0)
        # (mask | k, k) is reached only from mask, so assign instead of taking a minimum.
        cost[mask | (1 << ks), ks] = via[best_j[ks], ks]
        parent[mask | (1 << ks), ks] = best_j[ks]
    if m == 0:
        return [start]
    j, mask, rev = int(np.argmin(cost[full])), full, []
    while j >= 0:
        rev.append(j + 1)
        j, mask = int(parent[mask, j]), mask & ~(1 << j)
    return [perm[0]] + [perm[i] for i in reversed(rev)]


def _nearest_neighbour_via(d: np.ndarray, start: int, second: int) -> list[int]:
    """Greedy path forced through `second` right after the start."""
    visited = np.zeros(d.shape[0], dtype=bool)
    visited[[start, second]] = True
    order = [start, second]
    for _ in range(d.shape[0] - 2):
        order.append(int(np.argmin(np.where(visited, np.inf, d[order[-1]]))))
        visited[order[-1]] = True
    return order


def heuristic_path(dist: np.ndarray, start: int, restarts: int = 8) -> list[int]:
    """improve_path from the greedy path and from `restarts` variants that go first to one of
    the start's nearest neighbours; the shortest wins (the first on ties).

    One local search leaves 2-4 % of random 9-point instances more than 5 % above the optimum
    (mean gap 0.4 %); with 8 restarts none of 2000 were (max 4.6 %, mean 0.01 %).
    Deterministic, no randomness; ~1 s for 300 SPs.
    """
    d = _check(dist, start)
    best = improve_path(d, greedy_path(d, start))
    best_len = path_length(d, best)
    eps = 1e-9 * max(1.0, float(d.max()))
    near = [int(j) for j in np.argsort(d[start], kind="stable") if j != start][:restarts]
    for j in near:
        cand = improve_path(d, _nearest_neighbour_via(d, start, j))
        cand_len = path_length(d, cand)
        if cand_len < best_len - eps:
            best, best_len = cand, cand_len
    return best


def order_positions(dist: np.ndarray, start: int, restarts: int = 8,
                    use: str = "improved") -> Ordering:
    """Exact order for n <= AUTO_EXACT_N positions, else heuristic_path (greedy + 2-opt/Or-opt
    with restarts); the thesis' greedy order and length are reported too. use="greedy" makes
    the greedy order the one used (`order`, `length`); the improved length is reported still."""
    if use not in ORDERS:
        raise ValueError(f"use: expected one of {', '.join(ORDERS)}, got {use!r}")
    d = _check(dist, start)
    g = greedy_path(d, start)
    order = (exact_path(d, start) if d.shape[0] <= AUTO_EXACT_N
             else heuristic_path(d, start, restarts))
    lg, lo = path_length(d, g), path_length(d, order)
    if lo > lg:  # cannot happen with exact or improve; keep the promise "never worse"
        order, lo = g, lg
    if use == "greedy":
        return Ordering(order=g, greedy_order=g, length=lg, greedy_length=lg, improved_length=lo,
                        used=use)
    return Ordering(order=order, greedy_order=g, length=lo, greedy_length=lg, improved_length=lo)
