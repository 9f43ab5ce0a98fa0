"""The Prior-Knowledge phase (thesis §3.3, §3.4.7): prior model -> ordered scanning positions.

run_pk() chains the stages, each in its own module: candidates (§3.3.1), visibility (§3.3.2,
§3.3.3), greedy selection (§3.3.4), ordering (§3.3.5), model division (§3.4.7).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from ess.config import Config, config_to_dict
from ess.errors import InputError
from ess.maps import DenseGrid
from ess.planning import candidates as cand
from ess.planning import visibility as vis
from ess.planning.division import PartMap, divide, part_of
from ess.planning.grid2d import FREE, Grid2D
from ess.planning.ordering import order_positions
from ess.planning.plan import Plan, ScanningPosition
from ess.planning.prior import Prior
from ess.planning.selection import greedy_max_coverage

log = logging.getLogger(__name__)


@dataclass
class PkResult:
    """The plan and what its figure and report need besides it."""

    plan: Plan
    grid: Grid2D  # the projected prior (not inflated)
    seen_cells: np.ndarray  # (H, W) bool: cells seen from the plan's SPs (Fig. 3.5)
    timings_s: dict
    parts: PartMap | None = None  # the model division (§3.4.7); None when undivided


def _planning_grid(prior: Prior) -> Grid2D:
    """The projected prior; a model of occupied voxels only (a digital twin) knows no free
    space, so there everything that is not an obstacle is free."""
    if prior.grid.count(FREE) == 0:
        return prior.grid.with_unknown_as(FREE)
    return prior.grid


def _targets(prior: Prior, config: Config) -> np.ndarray:
    """Model voxels that count for coverage: occupied, in the height band above the floor
    (§3.4.5: floor and roof would otherwise dominate every gain), and, in a built world,
    inside the hall: its walls are the building, not the equipment to check."""
    centres = prior.occupancy.occupied_centers()
    lo, hi = config.planner.target_band
    z = centres[:, 2] - prior.floor_z
    keep = (z >= lo) & (z <= hi)
    if prior.hall_bounds is not None:
        hall_min, hall_max = prior.hall_bounds
        keep &= np.all((centres[:, :2] > hall_min[:2]) & (centres[:, :2] < hall_max[:2]), axis=1)
    return np.ascontiguousarray(centres[keep])


def _visibility(prior: Prior, grid: Grid2D, cells: np.ndarray, config: Config,
                progress: bool) -> tuple[list[np.ndarray], int, np.ndarray | None]:
    """(covered element sets per candidate, universe size, 3D targets or None)."""
    p, tls = config.planner, config.tls
    mode = p.visibility_mode if prior.kind == "3d" else "2d"
    if mode == "2d":
        sets = vis.visibility_2d(grid, cells, tls.max_range_m, tls.min_range_m,
                                 p.angle_step_2d_deg, p.circle, progress)
        return sets, grid.width * grid.height, None
    targets = _targets(prior, config)
    if len(targets) == 0:
        raise InputError("no occupied voxels in the target height band "
                         f"{p.target_band} m above the floor at z = {prior.floor_z:.2f} m",
                         path=prior.source)
    dense = DenseGrid.from_map(prior.occupancy)
    xyz = _positions(grid, cells, prior.floor_z + tls.height_m)
    nadir = 90.0 + tls.v_min_deg  # the cone below the lowest ray
    if mode == "tls":
        reference = prior.occupancy if p.traversal == "castray" else None
        sets = vis.tls_visibility(dense, xyz, targets, tls.min_range_m, tls.max_range_m,
                                  nadir, reference, progress)
    else:
        phi_min, phi_max = tls.polar_range_deg
        dirs = vis.sphere_directions(p.angle_step_3d_deg, p.angle_step_3d_deg, phi_max)
        sets = vis.forward_visibility(dense, xyz, targets, dirs, tls.min_range_m,
                                      tls.max_range_m, progress)
    return sets, len(targets), targets


def _positions(grid: Grid2D, cells: np.ndarray, z: float) -> np.ndarray:
    xy = grid.cell_to_world(cells)
    return np.column_stack([xy, np.full(len(xy), z)])


def _order(inflated: Grid2D, nodes: np.ndarray, use: str):
    """Dijkstra distances between the nodes (cells, node 0 the start) in metres, then the
    visiting order from the start (`use`: improved or the thesis' greedy one)."""
    dist = inflated.pairwise_distances(nodes) * inflated.resolution
    try:
        return order_positions(dist, 0, use=use)
    except ValueError as err:
        raise InputError(f"scanning positions not connected on the inflated grid: {err}") from None


def _route(inflated: Grid2D, start_cell, sp_cells: np.ndarray, groups: list[np.ndarray],
           start_is_sp: bool, use: str = "improved"):
    """Visiting order of the SPs, group after group (one group unless the parts are processed
    sequentially, §3.4.7), each group ordered from where the previous one ended.
    Returns (SP indices in order, length, greedy length, improved length, path points)."""
    order = [0] if start_is_sp else []  # SP 0 is scanned where the robot stands
    length, greedy, improved, pieces = 0.0, 0.0, 0.0, []
    here = np.asarray(start_cell, np.int32)
    for members in groups:
        members = [int(m) for m in members if not (start_is_sp and m == 0)]
        if not members:
            continue
        nodes = np.vstack([here[None], sp_cells[members]])
        ordering = _order(inflated, nodes, use)
        pieces.append(_path_xy(inflated, nodes, ordering.order))
        order += [members[n - 1] for n in ordering.order[1:]]
        length += ordering.length
        greedy += ordering.greedy_length
        improved += ordering.improved_length
        here = sp_cells[order[-1]]
    if not pieces:  # a single SP at the start
        pieces.append(inflated.cell_to_world(here[None]))
    return order, length, greedy, improved, np.vstack(pieces)


def _path_xy(inflated: Grid2D, nodes: np.ndarray, order: list[int]) -> np.ndarray:
    pieces = [inflated.cell_to_world(nodes[order[:1]])]
    for a, b in zip(order[:-1], order[1:]):
        cells = inflated.shortest_path(tuple(nodes[a]), tuple(nodes[b]))
        pieces.append(inflated.cell_to_world(cells[1:]))
    return np.vstack(pieces)


def _heading(path_xy: np.ndarray, point: np.ndarray) -> float:
    """Direction of travel when arriving at `point` along the path (0 for the first)."""
    i = int(np.argmin(np.linalg.norm(path_xy - point, axis=1)))
    if i == 0:
        return 0.0
    d = path_xy[i] - path_xy[max(0, i - 3)]
    return math.degrees(math.atan2(d[1], d[0]))


def _select(sets, universe, config: Config, cells: np.ndarray, labels: np.ndarray | None,
            start_index: int | None, notes: list[str]) -> list[int]:
    """Greedy selection, one part after another when the model is divided (§3.4.7)."""
    p = config.planner
    if labels is None:
        sel = greedy_max_coverage(sets, universe, p.sps, p.min_gain, first=start_index)
        if sel.stopped != "max_sps":
            notes.append(f"selection stopped at {len(sel.indices)} of {p.sps} SPs: {sel.stopped}")
        return sel.indices
    parts = part_of(labels, cells)
    chosen: list[int] = []
    covered = np.zeros(universe, bool)
    for k in range(int(labels.max()) + 1):
        members = np.flatnonzero(parts == k)
        # Elements already covered by earlier parts no longer count.
        part_sets = [s[~covered[s]] for s in (sets[i] for i in members)]
        first = None
        if k == 0 and start_index is not None and parts[start_index] == 0:
            first = int(np.flatnonzero(members == start_index)[0])
        sel = greedy_max_coverage(part_sets, universe, p.sps, p.min_gain, first=first)
        picked = [int(members[i]) for i in sel.indices]
        if len(picked) < p.sps:
            notes.append(f"part {k}: {len(picked)} of {p.sps} SPs ({sel.stopped})")
        for i in picked:
            covered[sets[i]] = True
        chosen += picked
    return chosen


def run_pk(prior: Prior, config: Config, start_xy: tuple[float, float],
           progress: bool = True) -> PkResult:
    p, robot, tls = config.planner, config.robot, config.tls
    rng = np.random.default_rng(p.seed)
    timings, t0, notes = {}, time.perf_counter(), []
    grid = _planning_grid(prior)
    inflated = grid.inflate(robot.inflation_m)
    start_cell = cand.resolve_start(inflated, start_xy, prior.source)
    reachable = cand.reachable_mask(inflated, start_cell)
    cells = cand.sample_candidates(inflated, reachable, p.candidate_step_m, rng,
                                   p.candidate_offset_m, p.max_redraws)
    if len(cells) == 0:
        raise InputError(f"no scanning position candidates: no free reachable cell on the "
                         f"{p.candidate_step_m} m lattice (robot inflation "
                         f"{robot.inflation_m:.2f} m)", path=prior.source)
    start_index = None
    if p.first == "start":  # the start scans too: it is candidate 0
        cells = np.vstack([np.asarray(start_cell, np.int32)[None], cells])
        start_index = 0
    timings["candidates"] = time.perf_counter() - t0

    sets, universe, targets = _visibility(prior, grid, cells, config, progress)
    timings["visibility"] = time.perf_counter() - t0 - sum(timings.values())

    labels = divide(reachable & (inflated.data == FREE), p.parts) if p.parts > 1 else None
    chosen = _select(sets, universe, config, cells, labels, start_index, notes)
    if len(chosen) < p.sps * p.parts and len(cells) < p.sps * p.parts:
        notes.append(f"only {len(cells)} candidates for {p.sps * p.parts} SPs")
    timings["selection"] = time.perf_counter() - t0 - sum(timings.values())

    # Path: from the start through every SP (the start is SP 0 when first=start).
    sp_cells = cells[chosen]
    sp_parts = part_of(labels, sp_cells) if labels is not None else np.zeros(len(chosen), int)
    start_is_sp = start_index is not None and chosen[:1] == [start_index]
    if labels is not None and p.part_mode == "sequential":
        groups = [np.flatnonzero(sp_parts == k) for k in range(p.parts)]
    else:
        groups = [np.arange(len(chosen))]
    sp_order, length, greedy_length, improved_length, path_xy = _route(
        inflated, start_cell, sp_cells, groups, start_is_sp, p.order)
    timings["ordering"] = time.perf_counter() - t0 - sum(timings.values())

    covered = np.zeros(universe, bool)
    sps = []
    z = prior.floor_z + tls.height_m
    for j in sp_order:
        new = sets[chosen[j]]
        gain = int(np.count_nonzero(~covered[new]))
        covered[new] = True
        x, y = grid.cell_to_world(sp_cells[j:j + 1])[0]
        sps.append(ScanningPosition(x=float(x), y=float(y), z=float(z), gain=gain,
                                    coverage=float(covered.sum() / max(universe, 1)),
                                    part=int(sp_parts[j]),
                                    heading_deg=_heading(path_xy, np.array([x, y]))))
    mission_s = len(sps) * tls.scan_duration_s + length / robot.speed_m_s
    plan = Plan(scanning_positions=sps, path_length_m=float(length),
                greedy_path_length_m=float(greedy_length), path_xy=path_xy, order=p.order,
                improved_path_length_m=float(improved_length),
                estimated_mission_time_s=float(mission_s),
                coverage=float(covered.sum() / max(universe, 1)),
                candidates_xy=grid.cell_to_world(cells),
                parameters={"prior": str(prior.source), "prior_kind": prior.kind,
                            "floor_z": float(prior.floor_z), "start": [float(v) for v in start_xy],
                            "candidates": int(len(cells)), "universe": int(universe),
                            "visibility": p.visibility_mode if prior.kind == "3d" else "2d",
                            "config": config_to_dict(config)},
                notes=notes)
    seen = _seen_cells(grid, sps, sets, chosen, targets, config, progress)
    timings["total"] = time.perf_counter() - t0
    parts = PartMap.from_grid(labels, inflated) if labels is not None else None
    return PkResult(plan=plan, grid=grid, seen_cells=seen, timings_s=timings, parts=parts)


def _seen_cells(grid: Grid2D, sps, sets, chosen, targets, config: Config,
                progress: bool) -> np.ndarray:
    """Cells seen from the SPs for the figure: 2D visited cells, and in 3D also the columns
    of every visible model voxel."""
    cells = grid.world_to_cell(np.array([[sp.x, sp.y] for sp in sps]))
    seen = np.zeros(grid.width * grid.height, bool)
    for s in vis.visibility_2d(grid, cells, config.tls.max_range_m, config.tls.min_range_m,
                               config.planner.angle_step_2d_deg, config.planner.circle,
                               progress=False):
        seen[s] = True
    if targets is not None:
        idx = np.unique(np.concatenate([sets[i] for i in chosen]))
        c = grid.world_to_cell(targets[idx, :2])
        ok = (c[:, 0] >= 0) & (c[:, 0] < grid.width) & (c[:, 1] >= 0) & (c[:, 1] < grid.height)
        seen[c[ok, 1] * grid.width + c[ok, 0]] = True
    return seen.reshape(grid.height, grid.width)

