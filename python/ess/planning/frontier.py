"""Frontier-based exploration (thesis §2.6, the Naex baseline of §4.1) as a plain object.

Whoever drives the robot (the simulator's frontier mission, later the ROS node) feeds it the
LiDAR clouds and asks for the next goal; it never drives and never waits:

    planner = FrontierPlanner(config, resolution, floor_z)
    planner.add_cloud(points, sensor_pose)   # every LiDAR cloud, at the pose it was taken
    decision = planner.next_goal((x, y), elapsed_s)   # 'goal' (target) or 'stop' (reason)
    planner.failed(decision.target) / planner.arrived(decision.target)

The map is an OctoMap built from the clouds (inserted from their sensor origins, thinned to
one point per voxel). Each decision projects it over the robot's z band (the same grid the
NBS phase drives on, ess.planning.lidar_grid), inflates the obstacles by the robot's radius
(unknown cells are not inflated: a frontier borders them by definition) and takes:

- frontier cells: known-free cells with an unknown 8-neighbour (off the grid counts as
  unknown), reachable from the robot in the inflated grid, farther than goal_tolerance_m
  from every dead goal (failed, or reached without progress);
- clusters: their 8-connected components of at least min_cluster_cells cells;
- per cluster, the goal: its cell nearest to the cluster's centroid; the reward: the number
  of distinct unknown cells the cluster borders (the area a look there may reveal); the
  cost: the Dijkstra path length from the robot + cost_offset_m (a stop and turn per goal);
- the goal of the best reward / cost (ties: the first cluster in scan order).

When no 2D frontier is left the floor plan is known, but not the volume above and behind
it. With frontier.volumetric the planner goes on with 3D frontiers (ess.planning.frontier3d:
free voxels next to unknown ones, clustered, each looked at from a floor cell that sees it)
until the time budget is spent, so the baseline and ESS get the same time. A 3D target is
visited once: arrived or not, no target within goal_tolerance_m of it is chosen again.

It stops when no frontier is left, when the time budget (nbs.time_budget_s) is spent, or
after max_failures goals failed in a row; every stop says why.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from ess import maps
from ess.config import Config
from ess.maps import DenseGrid, OccupancyMap
from ess.planning.frontier3d import frontier_clusters_3d, viewpoint
from ess.planning.grid2d import FREE, UNKNOWN, Grid2D
from ess.planning.lidar_grid import floor_clearance, free_where_standing, lidar_band_grid
from ess.pointcloud import downsample

_EIGHT = np.ones((3, 3), bool)  # 8-connectivity for adjacency and for clusters


@dataclass
class Cluster:
    """One connected run of frontier cells."""

    cells: np.ndarray  # (K, 2) int (x, y) cells
    reward: int  # distinct unknown cells the cluster borders
    goal: tuple[int, int]  # its cell nearest to the centroid
    cost_m: float = np.inf  # path length to the goal + cost offset

    @property
    def score(self) -> float:
        return self.reward / self.cost_m if self.cost_m > 0 else np.inf


@dataclass
class FrontierDecision:
    """What to do next, and why."""

    action: str  # 'goal' (drive to target) or 'stop'
    reason: str
    target: tuple[float, float] | None = None
    reward: int = 0
    cost_m: float = 0.0
    frontier_cells: int = 0  # frontier cells (2D) or voxels (3D)
    clusters: list = field(default_factory=list)  # Cluster (2D) or Cluster3D
    kind: str = "2d"  # '2d': a floor-plan frontier; '3d': a volumetric one (module doc)
    look_at: tuple[float, float, float] | None = None  # 3D: the target seen from `target`


def frontier_mask(grid: Grid2D) -> np.ndarray:
    """(height, width) bool: free cells with an unknown 8-neighbour (off the grid = unknown)."""
    unknown = np.pad(grid.data == UNKNOWN, 1, constant_values=True)
    near_unknown = ndimage.binary_dilation(unknown, structure=_EIGHT)[1:-1, 1:-1]
    return (grid.data == FREE) & near_unknown


def frontier_clusters(grid: Grid2D, mask: np.ndarray, min_cells: int) -> list[Cluster]:
    """The 8-connected components of `mask` with at least min_cells cells, in label order
    (row-major scan of the grid), each with its reward and goal cell (cost not yet known)."""
    labels, n = ndimage.label(mask, structure=_EIGHT)
    unknown = np.pad(grid.data == UNKNOWN, 1, constant_values=True)
    out = []
    for i, where in enumerate(ndimage.find_objects(labels), start=1):
        ys, xs = np.nonzero(labels[where] == i)
        if len(xs) < min_cells:
            continue
        xs, ys = xs + where[1].start, ys + where[0].start
        # Unknown cells bordering the cluster: its cells dilated, in the padded frame.
        y0, x0 = where[0].start, where[1].start
        h, w = where[0].stop - y0 + 2, where[1].stop - x0 + 2
        own = np.zeros((h, w), bool)
        own[ys - y0 + 1, xs - x0 + 1] = True  # padded frame, offset (y0 - 1, x0 - 1) + 1
        ring = ndimage.binary_dilation(own, structure=_EIGHT)
        reward = int((ring & unknown[y0:y0 + h, x0:x0 + w]).sum())
        cells = np.column_stack([xs, ys])
        c = cells.mean(axis=0)
        g = cells[int(np.argmin(((cells - c) ** 2).sum(axis=1)))]
        out.append(Cluster(cells, reward, (int(g[0]), int(g[1]))))
    return out


def navigation_grids(grid: Grid2D, cell, radius_m: float) -> tuple[Grid2D, Grid2D]:
    """(grid, grid inflated by radius_m) with the robot's disc at `cell` free in both, also
    after the inflation: it stands there, and a robot closer to a wall than its radius must
    still find its way out (as in the NBS phase). Unknown cells are not inflated."""
    grid = free_where_standing(grid, cell, radius_m)
    return grid, free_where_standing(grid.inflate(radius_m), cell, radius_m)


def choose(clusters: list[Cluster], distances_cells: np.ndarray, resolution: float,
           cost_offset_m: float) -> Cluster | None:
    """Sets each cluster's cost from the Dijkstra distances (cells, inf: unreachable) and
    returns the one of best reward / cost (None when no goal is reachable)."""
    best = None
    for c in clusters:
        d = distances_cells[c.goal[1], c.goal[0]]
        c.cost_m = float(d) * resolution + cost_offset_m
        if np.isfinite(d) and (best is None or c.score > best.score):
            best = c
    return best


class FrontierPlanner:
    """The LiDAR map, the dead goals and the frontier rule of one mission (module doc)."""

    def __init__(self, config: Config, resolution: float, floor_z: float):
        self.config, self.resolution, self.floor_z = config, float(resolution), float(floor_z)
        self.map = OccupancyMap(self.resolution)
        self.dead: list[tuple[float, float]] = []  # goals failed or reached without progress
        self.dead_targets: list[tuple[float, float, float]] = []  # 3D targets visited
        self.goal: FrontierDecision | None = None  # the goal being driven to
        self.failures = 0  # goals failed in a row
        self.clouds = 0
        self._stale = False
        self._known_at_goal = 0  # known cells (3D: voxels) when the current goal was chosen
        self._dense: tuple[int, DenseGrid] | None = None  # (clouds inserted, snapshot)

    # --- what the robot senses -------------------------------------------------------------
    def add_cloud(self, points, sensor_pose) -> int:
        """One LiDAR cloud in the map frame from sensor_pose (x, y, z[, yaw]); returns the
        points inserted (non-finite points are dropped, the rest thinned to one per voxel)."""
        pose = np.asarray(sensor_pose, np.float64).reshape(-1)
        if pose.shape not in ((3,), (4,)) or not np.isfinite(pose).all():
            raise ValueError(f"sensor_pose must be finite (x, y, z[, yaw]), got {pose}")
        points = downsample(points, self.resolution)
        if len(points) == 0:
            return 0
        self.map.insert_point_cloud_parallel(points, pose[:3], self.config.lidar.max_range_m)
        self.clouds += 1
        self._stale = True
        return len(points)

    def model(self) -> OccupancyMap:
        """The LiDAR map, its inner nodes brought up to date for reading."""
        if self._stale:
            self.map.update_inner()
            self._stale = False
        return self.map

    def snapshot(self) -> DenseGrid:
        """A dense snapshot of the map as it is now, made once per state of the map: an
        arrival's count and the next 3D decision (no cloud between them) share it."""
        if self._dense is None or self._dense[0] != self.clouds:
            self._dense = (self.clouds, DenseGrid.from_map(self.model(), padding=0))
        return self._dense[1]

    # --- decisions -------------------------------------------------------------------------
    def grids(self, position) -> tuple[Grid2D, Grid2D, tuple[int, int] | None]:
        """(projected grid, inflated navigation grid, robot cell or None when off the map)."""
        grid = lidar_band_grid(self.model(), self.config, self.floor_z)
        here = grid.world_to_cell(np.asarray(position, np.float64).reshape(1, 2))[0]
        if not grid.contains(here[None])[0]:
            return grid, grid.inflate(self.config.robot.inflation_m), None
        cell = (int(here[0]), int(here[1]))
        return (*navigation_grids(grid, cell, self.config.robot.inflation_m), cell)

    def next_goal(self, position, elapsed_s: float = 0.0) -> FrontierDecision:
        """The next frontier goal from `position` (x, y), or why to stop."""
        budget = self.config.nbs.time_budget_s
        if elapsed_s >= budget:
            return FrontierDecision("stop", f"time budget of {budget:g} s spent")
        fr = self.config.frontier
        if self.failures >= fr.max_failures:
            return FrontierDecision("stop", f"{self.failures} goals failed in a row")
        grid, nav, cell = self.grids(position)
        if cell is None:
            return FrontierDecision("stop", "the robot is outside its map")
        near_dead = self._near_dead(grid)
        mask = frontier_mask(grid) & nav.reachable(cell) & ~near_dead
        clusters = frontier_clusters(grid, mask, fr.min_cluster_cells)
        distances = nav.distances(cell)
        best = choose(clusters, distances, grid.resolution, fr.cost_offset_m)
        if best is None:
            if fr.volumetric:
                return self._next_goal_3d(grid, nav, distances, near_dead)
            return FrontierDecision("stop", "no frontier left", frontier_cells=int(mask.sum()),
                                    clusters=clusters)
        self._known_at_goal = int((grid.data != UNKNOWN).sum())
        x, y = grid.cell_to_world(np.array([best.goal], np.int32))[0]
        self.goal = FrontierDecision("goal", "best reward per cost", (float(x), float(y)),
                                     best.reward, best.cost_m, int(mask.sum()), clusters)
        return self.goal

    def _near_dead(self, grid: Grid2D) -> np.ndarray:
        """(height, width) bool: cells within goal_tolerance_m of a dead goal."""
        near = np.zeros(grid.shape, bool)
        if self.dead:
            yy, xx = np.indices(grid.shape)
            centres = grid.cell_to_world(np.column_stack([xx.ravel(), yy.ravel()]).astype(
                np.int32)).reshape(*grid.shape, 2)
            for x, y in self.dead:
                near |= np.hypot(centres[..., 0] - x, centres[..., 1] - y) \
                    <= self.config.frontier.goal_tolerance_m
        return near

    def _next_goal_3d(self, grid: Grid2D, nav: Grid2D, distances: np.ndarray,
                      near_dead: np.ndarray) -> FrontierDecision:
        """The best volumetric frontier by reward per path cost, or 'no frontier left';
        distances and near_dead (cells by a dead goal) are the 2D decision's."""
        fr, lidar = self.config.frontier, self.config.lidar
        dense = self.snapshot()
        clusters = frontier_clusters_3d(dense, self.floor_z,
                                        floor_clearance(self.config, self.resolution),
                                        fr.min_cluster_voxels)
        if self.dead_targets and clusters:
            dead = np.array(self.dead_targets)
            clusters = [c for c in clusters if np.min(np.linalg.norm(dead - c.target, axis=1))
                        > fr.goal_tolerance_m]
        ok = (nav.data == FREE) & np.isfinite(distances) & ~near_dead
        ok_xy = grid.cell_to_world(np.argwhere(ok)[:, ::-1].astype(np.int32))
        path_m = distances[ok] * grid.resolution
        sensor_z = self.floor_z + lidar.height_m
        best, best_score, best_cell = None, -np.inf, None
        for c in clusters:
            i = viewpoint(c.target, ok_xy, path_m, sensor_z, lidar, fr.view_band_m, self.map)
            if i is None:
                continue
            score = c.reward / (path_m[i] + fr.cost_offset_m)
            if score > best_score:
                best, best_score, best_cell = c, score, i
        voxels = sum(c.voxels for c in clusters)
        if best is None:
            return FrontierDecision("stop", "no frontier left", frontier_cells=voxels,
                                    clusters=clusters, kind="3d")
        self._known_at_goal = _known_voxels(dense)
        x, y = ok_xy[best_cell]
        self.goal = FrontierDecision(
            "goal", "best volumetric reward per cost", (float(x), float(y)), best.reward,
            float(path_m[best_cell] + fr.cost_offset_m), voxels, clusters, kind="3d",
            look_at=tuple(float(v) for v in best.target))
        return self.goal

    def failed(self, target) -> None:
        """The navigation gave the target up: never again near it (a 3D goal's look-at point
        stays open: another floor cell may see it)."""
        self.failures += 1
        self.dead.append((float(target[0]), float(target[1])))
        self.goal = None

    def arrived(self, target, position) -> int:
        """The robot reached the target (standing at position): returns the cells (3D goal:
        voxels) that became known since the goal was chosen. A 2D goal with fewer than
        min_progress_cells is dead; a 3D goal's look-at point is dead in any case."""
        self.failures = 0
        goal, self.goal = self.goal, None
        if goal is not None and goal.kind == "3d":
            self.dead_targets.append(goal.look_at)
            return _known_voxels(self.snapshot()) - self._known_at_goal
        grid, _, _ = self.grids(position)
        gained = int((grid.data != UNKNOWN).sum()) - self._known_at_goal
        if gained < self.config.frontier.min_progress_cells:
            self.dead.append((float(target[0]), float(target[1])))
        return gained


def _known_voxels(dense: DenseGrid) -> int:
    return int(dense.array().size - dense.count(maps.UNKNOWN))
