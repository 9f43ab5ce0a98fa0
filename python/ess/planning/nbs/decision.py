"""The Next-Best-Scan decision (thesis §3.4.4–§3.4.6) as a plain object: the mission runner
(simulator or robot) feeds it the models and asks where to scan next; it never drives.

Candidates are sampled in a square neighbourhood of the robot (lattice step chosen so their
number stays near `nbs.candidates`, each disturbed by N(0, σ)), kept when the robot's
footprint there is known free in the world model and reachable, at least `min_distance_m`
away; too few and the neighbourhood grows. The gain of each is the number of distinct
unknown voxels its rays meet first in the static model (inside the height band, beyond the
scanner's minimum range). The best candidate is the next SP unless its gain is below the
threshold: then the robot goes back to the start (§3.4.6).

With a `region` (§3.4.7, the parts processed one after another) candidates are kept only
inside it and only unknown voxels inside it count towards the gain (ess.planning.nbs.parts).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ess.config import Config
from ess.maps import DenseGrid, OccupancyMap
from ess.planning.grid2d import Grid2D
from ess.planning.lidar_grid import free_where_standing, lidar_band_grid
from ess.planning.nbs.core import gains
from ess.planning.visibility import sphere_directions


@dataclass
class Decision:
    """What to do next, and why."""

    action: str  # 'scan' (go to target and scan), 'return' (to the start), 'end',
    #   'next_part' (the current part is done, the next one starts: its PK SPs, then NBS)
    reason: str
    target: tuple[float, float] | None = None
    gain: int = 0
    candidates: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (N, 2) world
    gains: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    compute_s: float = 0.0  # how long the decision took
    part: int | None = None  # the part it was made in (sequential parts), else None


class Region(Protocol):
    """A region of the plane (ess.planning.nbs.parts.PartRegion is one)."""

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        """(M, 2 or 3) points -> (M,) bool, True inside."""

    def plane_mask(self) -> tuple[np.ndarray, float, tuple[float, float]]:
        """The region as a mask of cells for the core's gain (ess.planning.nbs.core.gains)."""


class NbsPlanner:
    def __init__(self, config: Config, floor_z: float, start_xy, rng: np.random.Generator):
        self.config, self.floor_z, self.rng = config, float(floor_z), rng
        self.start_xy = (float(start_xy[0]), float(start_xy[1]))
        tls = config.tls
        phi_min, phi_max = tls.polar_range_deg
        dirs = sphere_directions(config.nbs.gain_step_deg, config.nbs.gain_step_deg, phi_max)
        polar = np.degrees(np.arccos(np.clip(dirs[:, 2], -1, 1)))
        self.directions = np.ascontiguousarray(dirs[polar >= phi_min - 1e-9])
        self.rejected: list[tuple[float, float]] = []  # targets the robot could not reach

    def footprint_grid(self, world_model: OccupancyMap | DenseGrid) -> Grid2D:
        """Cells where the robot's footprint is known free in the world model (§3.4.4), or
        in a current snapshot of it."""
        grid = lidar_band_grid(world_model, self.config, self.floor_z)
        return grid.inflate(self.config.robot.inflation_m, unknown_as_occupied=True)

    def sample(self, footprint: Grid2D, position, region: Region | None = None) -> np.ndarray:
        """(N, 2) world positions of candidates around `position` (§3.4.4), inside `region`
        when one is given."""
        nbs = self.config.nbs
        here = footprint.world_to_cell(np.asarray(position, float)[None, :2])[0]
        if not footprint.contains(here[None])[0]:
            return np.zeros((0, 2))
        around = free_where_standing(footprint, here, self.config.robot.inflation_m)
        reachable = around.reachable(tuple(int(v) for v in here))
        side = nbs.neighbourhood_m
        found = np.zeros((0, 2))
        for _ in range(nbs.max_growths + 1):
            found = self._sample_square(footprint, reachable, position, side, region)
            if len(found) >= nbs.min_candidates:
                break
            side *= nbs.growth
        return found

    def _sample_square(self, footprint: Grid2D, reachable: np.ndarray, position, side: float,
                       region: Region | None):
        nbs = self.config.nbs
        step = side / np.sqrt(nbs.candidates)
        phase = self.rng.uniform(0, step, 2)
        axis = np.arange(-side / 2, side / 2, step)
        xs, ys = np.meshgrid(axis + phase[0], axis + phase[1])
        lattice = np.column_stack([xs.ravel(), ys.ravel()]) + np.asarray(position[:2], float)
        kept = []
        for point in lattice:
            for _ in range(nbs.max_redraws + 1):
                p = point + self.rng.normal(0.0, nbs.noise_sigma_m, 2)
                if self._valid(footprint, reachable, position, p, region):
                    kept.append(p)
                    break
        return np.array(kept).reshape(-1, 2)

    def _valid(self, footprint: Grid2D, reachable, position, p, region) -> bool:
        if region is not None and not region(p[None])[0]:
            return False
        if np.hypot(*(p - np.asarray(position[:2]))) < self.config.nbs.min_distance_m:
            return False
        if any(np.hypot(p[0] - x, p[1] - y) < 0.5 for x, y in self.rejected):
            return False
        c = footprint.world_to_cell(p[None])[0]
        return bool(footprint.contains(c[None])[0] and reachable[c[1], c[0]])

    def decide(self, world_model: OccupancyMap | DenseGrid, static_model: OccupancyMap,
               position, region: Region | None = None,
               static_grid: DenseGrid | None = None) -> Decision:
        """The next SP from the current models (§3.4.6); candidates and the voxels of their
        gain restricted to `region` when one is given (§3.4.7). static_grid: a current
        snapshot of static_model when the caller has one."""
        nbs, tls = self.config.nbs, self.config.tls
        cands = self.sample(self.footprint_grid(world_model), position, region)
        if len(cands) == 0:
            return Decision("return", "no reachable candidate")
        z = self.floor_z + tls.height_m
        xyz = np.column_stack([cands, np.full(len(cands), z)])
        band = (self.floor_z + nbs.gain_band[0], self.floor_z + nbs.gain_band[1])
        grid = static_grid if static_grid is not None else DenseGrid.from_map(static_model)
        g = gains(grid, xyz, self.directions, tls.min_range_m, tls.max_range_m, band,
                  region=None if region is None else region.plane_mask())
        best = int(np.argmax(g))
        if g[best] < nbs.gain_threshold:
            return Decision("return", f"best gain {int(g[best])} below threshold "
                            f"{nbs.gain_threshold}", candidates=cands, gains=g)
        return Decision("scan", "highest gain", (float(cands[best, 0]), float(cands[best, 1])),
                        int(g[best]), cands, g)
