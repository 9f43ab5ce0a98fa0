"""People in the simulated hall (`people:` in the config): the operator and walkers.

Both are vertical cylinders of a person's size (config `radius_m`, `height_m`, standing on
the floor) that the simulated LiDAR sees (ess.sim.lidar: a ray ends on the nearer of a
person and the hall); nothing else does:
- the navigation does not stop for them (a real stack would wait or swerve; not modelled);
- the TLS does not see them: the thesis' operator stands behind the robot while it scans,
  and a walker crossing a scan of minutes leaves a thin streak that the scans' registration
  and cleaning remove; the simulated TLS samples the static truth.

The operator (§3.4.3: why the 60° / 2 m filter is there) walks `operator_distance_m` behind
the robot along the path it drove, so on a straight drive they stand inside the filtered
sector; where the robot turns, and when it sets off in a new direction from an SP, they are
briefly outside it, as a real operator is, and the dynamic-object eraser has to remove what
the LiDAR saw of them.

Walkers go to and fro at `walker_speed_m_s` on routes between two random free cells of the
truth (the shortest path on its grid, inflated by their radius, at least `min_route_m`
long), each starting at a random point of its round trip; in a hall the routes cross the
robot's. Their positions are a function of time only, so the state is a few arrays.
"""

from __future__ import annotations

import math

import numpy as np

from ess.config import PeopleConfig
from ess.planning.grid2d import FREE, Grid2D

ROUTE_TRIES = 50  # random cell pairs tried per walker for a route long enough


class People:
    """The operator and the walkers of one mission; see the module doc."""

    def __init__(self, config: PeopleConfig, grid: Grid2D, start_xy, floor_z: float,
                 rng: np.random.Generator):
        self.config, self.floor_z, self.rng = config, float(floor_z), rng
        self.routes: list[np.ndarray] = []  # (K, 2) world polylines
        self.route_s: list[np.ndarray] = []  # arc length at each vertex
        self.offsets = np.zeros(0)  # where on its round trip each walker is at t = 0 (m)
        if config.walkers:
            self._plan_routes(grid, start_xy, config.walkers)

    def _plan_routes(self, grid: Grid2D, start_xy, n: int) -> None:
        walk = grid.inflate(self.config.radius_m + 0.5 * grid.resolution,
                            unknown_as_occupied=True)
        start = walk.world_to_cell(np.asarray(start_xy, np.float64).reshape(1, 2))[0]
        free = np.argwhere(walk.data == FREE)[:, ::-1]  # (x, y) cells
        if len(free) == 0:
            return
        if not (walk.contains(start[None])[0] and walk.data[start[1], start[0]] == FREE):
            start = free[np.argmin(((free - start) ** 2).sum(axis=1))]
        reach = walk.reachable(tuple(int(v) for v in start))
        cells = np.argwhere(reach)[:, ::-1]
        for _ in range(n):
            best = None
            for _ in range(ROUTE_TRIES):
                a, b = cells[self.rng.integers(len(cells), size=2)]
                path = walk.shortest_path(tuple(int(v) for v in a), tuple(int(v) for v in b))
                if len(path) < 2:
                    continue
                xy = walk.cell_to_world(path)
                s = np.r_[0.0, np.cumsum(np.hypot(*np.diff(xy, axis=0).T))]
                if best is None or s[-1] > best[1][-1]:
                    best = (xy, s)
                if s[-1] >= self.config.min_route_m:
                    break
            if best is not None:
                self.routes.append(best[0])
                self.route_s.append(best[1])
        lengths = np.array([s[-1] for s in self.route_s])
        self.offsets = self.rng.random(len(lengths)) * 2 * lengths

    def walker_xy(self, t: float) -> np.ndarray:
        """(W, 2) where the walkers are at time t (to and fro on their routes)."""
        out = np.zeros((len(self.routes), 2))
        for i, (xy, s) in enumerate(zip(self.routes, self.route_s)):
            length = s[-1]
            u = (self.offsets[i] + self.config.walker_speed_m_s * t) % (2 * length)
            q = u if u <= length else 2 * length - u
            out[i] = np.interp(q, s, xy[:, 0]), np.interp(q, s, xy[:, 1])
        return out

    def operator_xy(self, path: np.ndarray, yaw: float) -> np.ndarray:
        """Where the operator is: operator_distance_m back along `path` ((K, 2) true robot
        positions, oldest first, ending where it is now); behind its heading `yaw` when the
        path is shorter."""
        d = self.config.operator_distance_m
        p = np.asarray(path, np.float64).reshape(-1, 2)[::-1]
        seg = np.hypot(*np.diff(p, axis=0).T) if len(p) > 1 else np.zeros(0)
        s = np.r_[0.0, np.cumsum(seg)]
        if s[-1] >= d:
            return np.array([np.interp(d, s, p[:, 0]), np.interp(d, s, p[:, 1])])
        rest = d - s[-1]
        return p[-1] - rest * np.array([math.cos(yaw), math.sin(yaw)])

    def cylinders(self, t: float, path: np.ndarray | None = None, yaw: float = 0.0) -> np.ndarray:
        """(M, 5) rows (x, y, radius, z_bottom, z_top) of everyone at time t; the operator
        needs the robot's recent path (see operator_xy)."""
        xy = self.walker_xy(t)
        if self.config.operator and path is not None:
            xy = np.vstack([xy, self.operator_xy(path, yaw)[None]])
        c = self.config
        rows = np.zeros((len(xy), 5))
        rows[:, :2] = xy
        rows[:, 2] = c.radius_m
        rows[:, 3], rows[:, 4] = self.floor_z, self.floor_z + c.height_m
        return rows
