"""The robot's navigation LiDAR (Ouster OS0, §2.2.3) by ray casting in the ground truth.

One scan = every ray of the angular grid (0.2° × 0.7°, elevations −45…+45°: 1800 × 129 rays),
cast from the sensor in the truth's dense grid with the core's fast traversal. Unknown space
is passed through (a built world's model.bt holds only its surfaces). A ray ends where it
crosses the surface inside its first occupied voxel: the plane fitted to the reference points
of that voxel (ess.sim.surfels), or, in a world without a reference cloud, where it enters
the voxel (the model's surface at its resolution). The measured range gets Gaussian noise of
the scanner's σ at that range (1.5 cm near … 5 cm at 50 m), and only measured ranges within
[min_range, max_range] are returned, as the sensor reports nothing outside them.
Things that are not in the truth (people, an object a fault puts on a goal) are vertical
cylinders intersected analytically: a ray ends on the nearer of them and the truth.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ess import _core
from ess.config import ScannerConfig
from ess.sim.clouds import NO_OBJECT

if TYPE_CHECKING:
    from ess.sim.ground_truth import GroundTruth


def azimuths(h_fov_deg: float, h_step_deg: float) -> np.ndarray:
    """Degrees: 0…360° (exclusive) for a full turn, else h_fov centred on the x axis."""
    if h_fov_deg >= 360.0:
        return np.arange(int(round(360.0 / h_step_deg))) * h_step_deg
    return np.arange(-h_fov_deg / 2, h_fov_deg / 2 + 1e-9 * h_step_deg, h_step_deg)


def elevations(v_min_deg: float, v_max_deg: float, v_step_deg: float) -> np.ndarray:
    """Degrees from v_min up in v_step (v_max itself when it falls on the grid)."""
    return np.arange(v_min_deg, v_max_deg + 1e-9 * v_step_deg, v_step_deg)


def directions(az_deg: np.ndarray, el_deg: np.ndarray) -> np.ndarray:
    """(N,3) unit rays (x forward, z up), row by row of elevation; a ray at ±90° is cast once,
    not once per azimuth."""
    pole = np.abs(np.abs(el_deg) - 90.0) < 1e-9
    a, e = np.meshgrid(np.radians(az_deg), np.radians(el_deg[~pole]))
    rows = [np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)]
    rows += [np.array([[0.0, 0.0, np.sign(v)]]) for v in el_deg[pole]]
    return np.ascontiguousarray(np.concatenate(rows))


def scan_directions(config: ScannerConfig) -> np.ndarray:
    """All rays of one scan of `config` in the sensor frame."""
    return directions(azimuths(config.h_fov_deg, config.h_step_deg),
                      elevations(config.v_min_deg, config.v_max_deg, config.v_step_deg))


def range_sigma(config: ScannerConfig, r: np.ndarray) -> np.ndarray:
    """σ of the range noise at each range: linear from min to max range, constant outside
    (vectorised ScannerConfig.range_noise_at)."""
    return np.interp(r, [config.min_range_m, config.max_range_m],
                     [config.range_noise_m, config.range_noise_far_m])


def chord_ranges(origin: np.ndarray, directions: np.ndarray, centres: np.ndarray,
                 resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """Distances along each unit ray to where it enters and leaves the voxel centred at
    centres[i] (slab method; entry 0 when the origin is inside that voxel)."""
    o = np.asarray(origin, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (centres - 0.5 * resolution - o) / directions
        t2 = (centres + 0.5 * resolution - o) / directions
        near, far = np.fmin(t1, t2), np.fmax(t1, t2)  # nan (parallel axis) does not count
    parallel = directions == 0
    near[parallel], far[parallel] = -np.inf, np.inf
    return np.maximum(near.max(axis=1), 0.0), far.min(axis=1)


CONTINUE_TIMES = 3  # a ray may pass this many voxels that the surface only clips


def surface_hits(world: GroundTruth, origin: np.ndarray, directions: np.ndarray, max_range: float,
                 threads: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rays cast in the truth to the surface: (rows of the rays that hit, ascending; the range
    of each; the centre of the voxel it ended in).

    Without a reference cloud a ray ends where it enters its first occupied voxel. With one,
    it ends on the voxel's surfel plane (ess.sim.surfels); when that plane lies beyond the
    voxel along the ray -- the surface only clips the voxel's corner -- the ray goes on to
    the next occupied voxel (up to CONTINUE_TIMES of them).
    """
    o = np.asarray(origin, np.float64)
    if world.has_reference:
        return world.surfel_field.cast_hits(o, directions, max_range, CONTINUE_TIMES, threads)
    hit, end = world.dense.cast_rays(o, directions, max_range, ignore_unknown=True,
                                     threads=threads)
    rays = np.flatnonzero(hit)
    end = np.asarray(end)[rays]
    return rays, chord_ranges(o, directions[rays], end, world.resolution)[0], end


def noisy_ranges(ranges: np.ndarray, config: ScannerConfig,
                 rng: np.random.Generator) -> np.ndarray:
    """Measured ranges: each true range plus its noise (one standard normal draw per range)."""
    return ranges + rng.standard_normal(len(ranges)) * range_sigma(config, ranges)


def measure(origin: np.ndarray, directions: np.ndarray, ranges: np.ndarray,
            config: ScannerConfig, rng: np.random.Generator | None,
            rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Noisy points along the rays and the mask of rays whose measured range is in the window.
    rows: ray i runs along directions[rows[i]] (the hit rays of a scan, without their copy)."""
    if rng is not None:
        ranges = noisy_ranges(ranges, config, rng)
    return _core._ray_points(np.asarray(origin, np.float64),
                             np.ascontiguousarray(directions, np.float64), rows, ranges,
                             config.min_range_m, config.max_range_m)


def _rotate(v: np.ndarray, yaw: float) -> np.ndarray:
    """(N,3) rows turned by yaw about z (in C++: numpy's arithmetic, 4x faster)."""
    return _core._rotate_yaw(np.ascontiguousarray(v, np.float64), float(np.cos(yaw)),
                             float(np.sin(yaw)))


def reframe(points: np.ndarray, origin: np.ndarray, yaw: float, new_origin: np.ndarray,
            new_yaw: float) -> np.ndarray:
    """Points seen from (origin, yaw) placed as if seen from (new_origin, new_yaw): turned
    back by yaw about the origin, then by new_yaw, in one C++ pass."""
    return _core._reframe(np.ascontiguousarray(points, np.float64),
                          np.asarray(origin, np.float64), float(np.cos(-yaw)),
                          float(np.sin(-yaw)), float(np.cos(new_yaw)), float(np.sin(new_yaw)),
                          np.asarray(new_origin, np.float64))


def cylinder_ranges(origin: np.ndarray, directions: np.ndarray,
                    cylinders: np.ndarray) -> np.ndarray:
    """(N,) distance along each unit ray to where it first enters one of the vertical
    cylinders, rows (x, y, radius, z_bottom, z_top); inf where it enters none. A cylinder
    the origin is inside is not seen (a person the sensor stands in)."""
    o = np.asarray(origin, np.float64)
    d = np.asarray(directions, np.float64)
    best = np.full(len(d), np.inf)
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    for cx, cy, r, z0, z1 in np.asarray(cylinders, np.float64).reshape(-1, 5):
        ox, oy = o[0] - cx, o[1] - cy
        c = ox * ox + oy * oy - r * r
        if c <= 0 and z0 <= o[2] <= z1:
            continue
        b = 2.0 * (ox * d[:, 0] + oy * d[:, 1])
        disc = b * b - 4.0 * a * c
        with np.errstate(invalid="ignore", divide="ignore"):
            t = (-b - np.sqrt(disc)) / (2.0 * a)  # entry through the side
            z = o[2] + t * d[:, 2]
            side = (disc >= 0) & (a > 0) & (t > 0) & (z >= z0) & (z <= z1)
            # through the top (or bottom) cap, for a sensor above (below) the cylinder
            cap = z1 if o[2] > z1 else z0 if o[2] < z0 else np.nan
            tc = (cap - o[2]) / d[:, 2]
            px, py = ox + tc * d[:, 0], oy + tc * d[:, 1]
            top = (tc > 0) & (px * px + py * py <= r * r)
        hit = np.where(side, t, np.inf)
        hit = np.where(top & (tc < hit), tc, hit)
        best = np.minimum(best, hit)
    return best


class LidarScan(NamedTuple):
    points: np.ndarray  # (N,3) float64, world frame
    origin: np.ndarray  # (3,) the sensor's position, the origin to insert the cloud from


class LidarModel:
    """The LiDAR of a ScannerConfig (config.lidar); directions are computed once."""

    def __init__(self, config: ScannerConfig, threads: int = 0):
        self.config = config
        self.threads = threads
        self.directions = scan_directions(config)
        self.last_occluded = np.zeros((0, 3))  # the last scan's points on occluders (true)

    @property
    def n_rays(self) -> int:
        return len(self.directions)

    def origin(self, world: GroundTruth, pose) -> np.ndarray:
        """Sensor position of a robot pose (x, y, yaw[, ...]): height_m above the floor."""
        return np.array([pose[0], pose[1], world.floor_z + self.config.height_m], np.float64)

    def scan(self, world: GroundTruth, pose, rng: np.random.Generator | None = None,
             reported_pose=None, occluders: np.ndarray | None = None,
             occluder_rng: np.random.Generator | None = None) -> LidarScan:
        """One revolution at the true pose (x, y, yaw): points in the world frame (rng None:
        no noise). reported_pose: the pose the robot believes it has (pose noise); the cloud
        and origin are then where it would register them, as a mapping stack would.
        occluders: (K, 5) vertical cylinders (x, y, radius, z_bottom, z_top) that are not in
        the truth (people, an object put there); a ray ends on the nearer of them and the
        truth, and their points get their range noise from occluder_rng, so the draws from
        rng are those of the scan without them."""
        return self.scan_labelled(world, pose, rng, reported_pose, labels=False,
                                  occluders=occluders, occluder_rng=occluder_rng)[0]

    def scan_labelled(self, world: GroundTruth, pose, rng: np.random.Generator | None = None,
                      reported_pose=None, labels: bool = True,
                      occluders: np.ndarray | None = None,
                      occluder_rng: np.random.Generator | None = None
                      ) -> tuple[LidarScan, np.ndarray]:
        """scan() and the (N,) int32 object id of each point: the majority id of the truth
        voxel its ray ended in (as the TLS model labels its points; NO_OBJECT without a
        reference cloud or when labels is False, and on an occluder)."""
        origin = self.origin(world, pose)
        dirs = _rotate(self.directions, pose[2])
        rays, ranges, end = surface_hits(world, origin, dirs, self.config.max_range_m,
                                         self.threads)
        points, kept = measure(origin, dirs, ranges, self.config, rng, rows=rays)
        ids = np.full(len(points), NO_OBJECT, np.int32)
        if labels and world.has_reference and len(points):
            vox = world.voxel_index(end[kept])
            ids = np.where(vox >= 0, world.voxel_object_ids[vox], NO_OBJECT).astype(np.int32)
        if occluders is not None:
            self.last_occluded = np.zeros((0, 3))
        if occluders is not None and len(occluders):
            points, ids = self._occlude(origin, dirs, rays, ranges, kept, points, ids,
                                        occluders, occluder_rng)
        if reported_pose is not None:
            believed = self.origin(world, reported_pose)
            points = reframe(points, origin, pose[2], believed, reported_pose[2])
            origin = believed
        return LidarScan(points, origin), ids

    def _occlude(self, origin, dirs, rays, ranges, kept, points, ids, occluders, rng):
        """The points of a scan with the occluders in it: a ray whose occluder is nearer than
        the surface it hit (or that hit nothing) ends on the occluder instead."""
        occ = cylinder_ranges(origin, dirs, occluders)
        surface = np.full(len(dirs), np.inf)
        surface[rays] = ranges
        nearer = (occ < surface) & (occ <= self.config.max_range_m)
        if not nearer.any():
            return points, ids
        ray_of_point = rays[kept]
        keep = ~nearer[ray_of_point]
        extra, _ = measure(origin, dirs[nearer], occ[nearer], self.config, rng)
        self.last_occluded = extra
        return (np.vstack([points[keep], extra]),
                np.r_[ids[keep], np.full(len(extra), NO_OBJECT, np.int32)])
