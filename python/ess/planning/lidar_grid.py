"""The 2D grid a LiDAR-built model gives the robot (§3.3.1 applied to the dynamic model).

One definition for every planner that drives on what the LiDAR saw (the NBS phase's
footprint check, the frontier baseline): the projection over the robot's z band with the
band's bottom clear of the floor's range noise, and the disc the robot stands on set free.
"""

from __future__ import annotations

import numpy as np

from ess.config import Config
from ess.maps import DenseGrid, OccupancyMap
from ess.planning.grid2d import FREE, Grid2D


def lidar_band_grid(world_model: OccupancyMap | DenseGrid, config: Config,
                    floor_z: float) -> Grid2D:
    """The model (or a current snapshot of it) projected over planner.z_band above floor_z,
    not inflated.

    The band starts clear of the floor's LiDAR noise: floor hits scatter by about two
    range-noise sigmas above the floor voxel, and counted as obstacles they would wall
    the robot in (on the sample hall they doubled the occupied cells).
    """
    lo, hi = config.planner.z_band
    lo = max(lo, floor_clearance(config, world_model.resolution))
    return Grid2D.from_octree(world_model, floor_z + lo, floor_z + hi)


def floor_clearance(config: Config, resolution: float) -> float:
    """Height above the floor voxel that the floor's LiDAR hits stay below: about two
    range-noise sigmas plus a voxel."""
    noise = max(config.lidar.range_noise_m, config.lidar.range_noise_far_m)
    return 2.0 * noise + resolution


def free_where_standing(grid: Grid2D, cell, radius_m: float) -> Grid2D:
    """A copy of grid with the cells within radius_m (+ one cell) of `cell` free: where the
    robot stands is free, whatever its LiDAR could not see below itself."""
    data = grid.data.copy()
    r = int(np.ceil(radius_m / grid.resolution)) + 1
    yy, xx = np.ogrid[:data.shape[0], :data.shape[1]]
    data[(xx - int(cell[0])) ** 2 + (yy - int(cell[1])) ** 2 <= r * r] = FREE
    return Grid2D(data, grid.resolution, grid.origin)
