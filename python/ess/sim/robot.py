"""A kinematic Husky (§2.2.1) driving Dijkstra paths on the ground truth's 2D grid.

What is modelled: the navigation stack plans on the TRUTH (the real hall, whatever the prior
said) over the 8-connected cells of the projected grid inflated by the robot's radius; the
robot follows that path at speed_m_s with a trapezoidal speed profile (accel_m_s2 at the start
and the end of a drive; turning on the spot is skid-steer quick and takes no time); the LiDAR
is sampled every lidar_spacing_m of path and at the goal. A goal the truth blocks (in an
inflated obstacle, outside the grid, or not connected) is what a real stack would keep
re-planning for and then abort: the robot stays where it is, the clock advances by
timeout_s, and the drive is reported 'unreachable'. An optional time_limit_s (e.g. the
mission's remaining budget) stops a long drive where it is, reason 'timeout'.
Pose noise: the reported (estimated) pose is the true one plus independent N(0, σ_xy) on x
and y and N(0, σ_yaw) on yaw per pose, like a localisation error without drift (the
thesis measured ≈ 3 cm, §4.1); sensors always scan from the true pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ess.config import RobotConfig
from ess.planning.grid2d import FREE

if TYPE_CHECKING:
    from ess.sim.ground_truth import GroundTruth

UNREACHABLE_TIMEOUT_S = 60.0  # how long a navigation stack tries before it aborts a goal
LIDAR_SPACING_M = 0.5


@dataclass
class Drive:
    """One drive_to: poses are rows (x, y, yaw, t); `estimated` rows are what is reported."""

    goal: tuple[float, float]
    reached: bool
    reason: str  # 'reached' | 'unreachable' | 'timeout'
    distance_m: float
    poses: np.ndarray  # (K,4) true poses along the path (start and end included)
    estimated: np.ndarray  # (K,4) the same with pose noise
    lidar_poses: np.ndarray  # (M,4) true poses where a LiDAR cloud is taken
    lidar_estimated: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))

    @property
    def duration_s(self) -> float:
        return float(self.poses[-1, 3] - self.poses[0, 3])


class _Profile:
    """Trapezoidal speed profile over a path of length L: time at arc length and back."""

    def __init__(self, length: float, speed: float, accel: float):
        self.L, self.a = length, accel
        self.s_acc = min(speed**2 / (2 * accel), length / 2)  # run-up distance
        self.v = math.sqrt(2 * accel * self.s_acc)  # peak speed (speed, or less on short paths)
        self.t_acc = self.v / accel if self.v > 0 else 0.0
        self.T = 2 * self.t_acc + ((length - 2 * self.s_acc) / self.v if self.v > 0 else 0.0)

    def time_at(self, s: np.ndarray) -> np.ndarray:
        s = np.clip(np.asarray(s, np.float64), 0.0, self.L)
        cruise = self.t_acc + (s - self.s_acc) / max(self.v, 1e-12)
        up, down = np.sqrt(2 * s / self.a), self.T - np.sqrt(2 * (self.L - s) / self.a)
        return np.where(s < self.s_acc, up, np.where(s > self.L - self.s_acc, down, cruise))

    def distance_at(self, t: float) -> float:
        t = min(max(t, 0.0), self.T)
        if t < self.t_acc:
            return 0.5 * self.a * t**2
        if t > self.T - self.t_acc:
            return self.L - 0.5 * self.a * (self.T - t) ** 2
        return self.s_acc + self.v * (t - self.t_acc)


class Robot:
    """The simulated robot: true pose (x, y, yaw), clock t, odometer."""

    def __init__(self, world: GroundTruth, config: RobotConfig, start_xy=None,
                 pose_noise: tuple[float, float] = (0.0, 0.0),
                 rng: np.random.Generator | int | None = 0):
        self.world, self.config = world, config
        self.grid = world.grid.inflate(config.inflation_m, unknown_as_occupied=True)
        x, y = world.start_xy if start_xy is None else start_xy
        self.pose = np.array([float(x), float(y), 0.0])
        self.t, self.odometer_m = 0.0, 0.0
        self.sigma_xy, self.sigma_yaw = (float(v) for v in pose_noise)
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)

    @property
    def xy(self) -> tuple[float, float]:
        """The true position."""
        return float(self.pose[0]), float(self.pose[1])

    def wait(self, seconds: float) -> None:
        """Stands still (a TLS scan, an operator): only the clock moves."""
        if not seconds >= 0:
            raise ValueError(f"seconds must be >= 0, got {seconds}")
        self.t += float(seconds)

    def estimate(self, poses: np.ndarray) -> np.ndarray:
        """Reported poses: the true (x, y, yaw, t) rows plus pose noise."""
        out = np.array(poses, np.float64, copy=True).reshape(-1, 4)
        if self.sigma_xy > 0 or self.sigma_yaw > 0:
            noise = self.rng.standard_normal((len(out), 3)) * [self.sigma_xy, self.sigma_xy,
                                                                self.sigma_yaw]
            out[:, :3] += noise
            out[:, 2] = (out[:, 2] + np.pi) % (2 * np.pi) - np.pi
        return out

    def _free_cell(self, xy) -> tuple[int, int] | None:
        cell = self.grid.world_to_cell(np.asarray(xy, np.float64).reshape(1, 2))
        if not self.grid.contains(cell)[0] or self.grid.data[cell[0, 1], cell[0, 0]] != FREE:
            return None
        return int(cell[0, 0]), int(cell[0, 1])

    def _start_cell(self) -> tuple[int, int] | None:
        """The robot's cell, or the nearest free one (a pose a hair inside the inflation, e.g.
        after noise, is one the real stack would leave by its recovery)."""
        cell = self._free_cell(self.pose[:2])
        if cell is not None:
            return cell
        free = np.argwhere(self.grid.data == FREE)[:, ::-1]  # (x, y)
        if len(free) == 0:
            return None
        here = self.grid.world_to_cell(self.pose[None, :2])[0]
        x, y = free[np.argmin(((free - here) ** 2).sum(axis=1))]
        return int(x), int(y)

    def path_to(self, goal_xy) -> np.ndarray | None:
        """(K,2) world waypoints from the robot to goal_xy on the truth, or None if blocked."""
        goal, start = self._free_cell(goal_xy), self._start_cell()
        if goal is None or start is None:
            return None
        cells = self.grid.shortest_path(start, goal)
        if len(cells) == 0:
            return None
        xy = self.grid.cell_to_world(cells)
        xy[0], xy[-1] = self.pose[:2], goal_xy  # from where it is to exactly where it is sent
        return xy if len(xy) > 1 else np.vstack([xy, xy])

    def drive_to(self, goal_xy, lidar_spacing_m: float = LIDAR_SPACING_M,
                 timeout_s: float = UNREACHABLE_TIMEOUT_S,
                 time_limit_s: float | None = None) -> Drive:
        """Drives to goal_xy (see the module doc for what is modelled); updates pose and clock."""
        drive = self.plan_drive(goal_xy, lidar_spacing_m, time_limit_s=time_limit_s)
        if drive is None:  # the stack re-plans until it gives up; nothing moves
            t0 = self.t
            self.t += timeout_s
            poses = np.array([[*self.pose, t0], [*self.pose, self.t]])
            empty = np.zeros((0, 4))
            return Drive((float(goal_xy[0]), float(goal_xy[1])), False, "unreachable", 0.0,
                         poses, self.estimate(poses), empty, empty)
        self.commit(drive)
        return drive

    def plan_drive(self, goal_xy, lidar_spacing_m: float = LIDAR_SPACING_M,
                   time_limit_s: float | None = None,
                   stop_at_m: float | None = None) -> Drive | None:
        """The drive to goal_xy from the current pose and clock, not yet driven (None: the
        truth blocks the goal). It ends early after time_limit_s ('timeout') or after
        stop_at_m of path ('blocked': something the navigation does not see)."""
        if not lidar_spacing_m > 0:
            raise ValueError(f"lidar_spacing_m must be > 0, got {lidar_spacing_m}")
        goal = (float(goal_xy[0]), float(goal_xy[1]))
        path = self.path_to(goal)
        if path is None:
            return None
        return self.drive_along(path, goal, lidar_spacing_m, time_limit_s, stop_at_m)

    def drive_along(self, path: np.ndarray, goal, lidar_spacing_m: float = LIDAR_SPACING_M,
                    time_limit_s: float | None = None,
                    stop_at_m: float | None = None) -> Drive:
        """The drive along the (K,2) waypoints `path` from the current clock (see plan_drive)."""
        t0 = self.t
        seg = np.diff(path, axis=0)
        s = np.r_[0.0, np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))]
        yaw = np.arctan2(seg[:, 1], seg[:, 0])
        moving = np.hypot(seg[:, 0], seg[:, 1]) > 1e-12
        yaw = np.where(moving, yaw, np.nan)
        yaw = _fill_forward(yaw, self.pose[2])
        profile = _Profile(s[-1], self.config.speed_m_s, self.config.accel_m_s2)
        length, reason = s[-1], "reached"
        if time_limit_s is not None and profile.T > time_limit_s:
            length, reason = profile.distance_at(time_limit_s), "timeout"
        if stop_at_m is not None and stop_at_m < length:
            length, reason = max(0.0, float(stop_at_m)), "blocked"
        marks = np.arange(1, int(length / lidar_spacing_m + 1e-9) + 1) * lidar_spacing_m
        if len(marks) == 0 or length - marks[-1] > 1e-6:
            marks = np.r_[marks, length]  # and where the drive ends
        inner = s[(s > 0) & (s < length)]
        pose_s = np.r_[0.0, inner, length]
        poses, lidar = (self._along(path, s, yaw, q, profile, t0) for q in (pose_s, marks))
        return Drive((float(goal[0]), float(goal[1])), reason == "reached", reason,
                     float(length), poses, self.estimate(poses), lidar, self.estimate(lidar))

    def commit(self, drive: Drive) -> None:
        """The robot has driven `drive` to its end: pose, clock and odometer follow."""
        self.pose = drive.poses[-1, :3].copy()
        self.t = float(drive.poses[-1, 3])
        self.odometer_m += float(drive.distance_m)

    @staticmethod
    def _along(path, s, yaw, q, profile: _Profile, t0: float) -> np.ndarray:
        """(x, y, yaw, t) rows at arc lengths q; yaw of the segment being driven."""
        seg = np.clip(np.searchsorted(s, q, side="right") - 1, 0, len(yaw) - 1)
        x, y = np.interp(q, s, path[:, 0]), np.interp(q, s, path[:, 1])
        return np.stack([x, y, yaw[seg], t0 + profile.time_at(q)], axis=1)


def _fill_forward(yaw: np.ndarray, first: float) -> np.ndarray:
    """NaN entries take the previous yaw (the first one the robot's current yaw)."""
    out = yaw.copy()
    last = first
    for i, v in enumerate(out):  # a path has few segments; clarity over vectorising
        last = v if not np.isnan(v) else last
        out[i] = last
    return out
