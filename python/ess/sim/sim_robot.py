"""The simulated Husky behind the controller's interfaces (ess.control.interfaces).

One object plays every part on one simulated clock: the navigation stack (Dijkstra on the
truth, as ess.sim.robot models it), the TLS, the LiDAR, the localisation and the operator.
The mission loop moves the clock with `advance_to(t)`; `next_event()` says when something
next happens, so the loop jumps from event to event (a LiDAR cloud, a scan's end, a press).

Navigation, as a real stack behaves towards the controller:
- a goal is accepted when it is on the map; a goal the truth blocks (inside an obstacle, or
  cut off) is driven towards, to the reachable cell nearest to it, and re-planned for there
  without end: the controller's reach timeout decides (Fig. 3.8);
- `blockers` are obstacles the navigation does not see (glass, a chain, a low pallet): the
  robot stops in front of one and, after `robot.stuck_timeout_s` without progress, the
  goal fails (Nav2's progress checker);
- cancel stops the robot where it is; teleop velocities move it while nothing is in the way.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ess.config import Config
from ess.control.interfaces import Cloud, Joy, NavProgress, NavStatus
from ess.keys import coord_to_key, pack_keys
from ess.planning.grid2d import FREE
from ess.pointcloud import downsample
from ess.sim.clouds import PlyWriter
from ess.sim.ground_truth import GroundTruth
from ess.sim.lidar import LidarModel
from ess.sim.robot import Drive, Robot
from ess.sim.tls import TlsModel

TELEOP_STEP_S = 0.1  # integration step of teleop driving


@dataclass(frozen=True)
class Blocker:
    """A disc the navigation cannot see but the robot cannot pass (from time t_s on)."""

    x: float
    y: float
    radius_m: float
    t_s: float = 0.0


class SimRobot:
    """Navigation, Scanner, CloudSource, PoseSource, Clock and OperatorInput in one."""

    def __init__(self, truth: GroundTruth, config: Config, rng: np.random.Generator,
                 tls_ply: PlyWriter | None = None, lidar_ply: PlyWriter | None = None,
                 blockers: Sequence[Blocker] = ()):
        self.truth, self.config, self.rng = truth, config, rng
        noise = (config.robot.pose_noise_xy_m, math.radians(config.robot.pose_noise_yaw_deg))
        self.body = Robot(truth, config.robot, truth.start_xy, pose_noise=noise, rng=rng)
        self.lidar_model, self.tls_model = LidarModel(config.lidar), TlsModel(config.tls)
        self.tls_ply, self.lidar_ply = tls_ply, lidar_ply
        self.blockers = list(blockers)
        self.operator = None  # a ScriptedOperator, or None: no pad
        self.tls_keys = np.zeros(0, np.int64)  # sorted packed keys of the TLS points' voxels
        self.trajectory = [(0.0, *self.body.pose)]  # (t, x, y, yaw), true
        # (t, true x y z yaw, believed x y z yaw) of every LiDAR cloud: the localisation
        # error the maps were built with (Fig. 4.5); a simulation has the truth to compare.
        self.localisation: list[tuple] = []
        self.tls_scans = 0
        self.cleared_maps = 0
        self._clouds: list[Cloud] = []
        self._drive: Drive | None = None  # the drive being played
        self._drive_s: np.ndarray | None = None  # arc length at each of its poses
        self._marks_done = 0  # its LiDAR marks already taken
        self._status = NavStatus.IDLE
        self._failed_at = math.inf  # when a blocked drive's goal fails
        self._holding = False  # at the end of a drive towards a blocked goal: re-planning
        self._velocity = (0.0, 0.0)
        self._teleop_since_cloud = 0.0
        self._scan_end = -math.inf
        self.cloud_here()  # the LiDAR runs from the start

    # --- Clock, PoseSource, OperatorInput --------------------------------------------------
    def now(self) -> float:
        return self.body.t

    def pose(self) -> np.ndarray:
        return self.body.estimate(np.r_[self.true_pose(), self.body.t][None])[0, :3]

    def true_pose(self) -> np.ndarray:
        """(x, y, yaw) where the robot truly is now, on the drive being played too."""
        if self._drive is None:
            return self.body.pose.copy()
        return self._drive_pose(self.body.t)

    def _drive_pose(self, t: float) -> np.ndarray:
        poses = self._drive.poses
        x = float(np.interp(t, poses[:, 3], poses[:, 0]))
        y = float(np.interp(t, poses[:, 3], poses[:, 1]))
        i = min(int(np.searchsorted(poses[:, 3], t, side="right")), len(poses) - 1)
        return np.array([x, y, poses[i, 2]])

    def joy(self) -> Joy | None:
        return None if self.operator is None else self.operator.joy()

    # --- CloudSource ---------------------------------------------------------------------
    def clouds(self) -> list[Cloud]:
        out, self._clouds = self._clouds, []
        return out

    def _cloud(self, true_pose, believed, t: float) -> None:
        """One LiDAR cloud measured at the true pose, registered where the robot believes it
        is (as a mapping stack would)."""
        points, origin = self.lidar_model.scan(self.truth, true_pose[:3], self.rng,
                                               reported_pose=believed[:3])
        z = float(origin[2])  # the simulated localisation has no error in z
        self.localisation.append((t, *true_pose[:2], z, true_pose[2], *believed[:2], z,
                                  believed[2]))
        # Thinned here, once, to the voxel size the NBS phase thins to anyway (a centroid
        # stays in its voxel, so the phase keeps these points as they are): a 230k-point
        # cloud is sorted once, not twice, and lidar.ply holds what the model was built from.
        # Points that are not finite pass on, as a driver would send them: the phase drops
        # and counts them.
        thinned = downsample(points, self.truth.resolution)
        if self.lidar_ply is not None:
            self.lidar_ply.append(thinned)
        bad = points[~np.isfinite(points).all(axis=1)]
        self._clouds.append(Cloud(np.vstack([thinned, bad]) if len(bad) else thinned,
                                  np.r_[origin, believed[2]], t))

    def cloud_here(self) -> None:
        self._cloud(self.body.pose, self.pose(), self.body.t)

    # --- Scanner -------------------------------------------------------------------------
    def start_scan(self, position) -> dict:
        """A TLS scan from where the robot truly stands (the scans are registered to each
        other afterwards, so their points stay where they were measured)."""
        x, y = self.body.xy
        z = self.truth.floor_z + self.config.tls.height_m
        points, ids = self.tls_model.scan(self.truth, (x, y, z), self.rng)
        if self.tls_ply is not None:
            self.tls_ply.append(points, ids, scan=self.tls_scans)
        self.tls_scans += 1
        if len(points):  # the gathered TLS data, as the voxels its points fall in
            keys = pack_keys(coord_to_key(points, self.truth.resolution))
            self.tls_keys = np.union1d(self.tls_keys, keys)
        self._scan_end = self.body.t + self.config.tls.scan_duration_s
        return {"x_true": x, "y_true": y, "points": len(points)}

    def scan_finished(self) -> bool:
        return self.body.t >= self._scan_end

    # --- Navigation ----------------------------------------------------------------------
    def send_goal(self, x: float, y: float) -> None:
        self._stop_where_it_is()
        cell = self.body.grid.world_to_cell(np.array([[x, y]], np.float64))
        if not (math.isfinite(x) and math.isfinite(y) and self.body.grid.contains(cell)[0]):
            self._status = NavStatus.REJECTED
            return
        path = self.body.path_to((x, y))
        self._holding = path is None
        if path is None:  # blocked goal: as near as it gets, then re-plan there forever
            near = self._nearest_reachable((x, y))
            path = None if near is None else self.body.path_to(near)
        self._status = NavStatus.ACCEPTED
        if path is None:
            self._holding = True
            return
        spacing = self.config.nbs.lidar_spacing_m
        drive = self.body.drive_along(path, (x, y), spacing,
                                      stop_at_m=self._blocked_after(path))
        self._play(drive)

    def _nearest_reachable(self, xy) -> tuple[float, float] | None:
        grid = self.body.grid
        start = self.body._start_cell()
        if start is None:
            return None
        free = np.argwhere(grid.reachable(start))[:, ::-1]  # (x, y) cells
        if len(free) == 0:
            return None
        goal = grid.world_to_cell(np.asarray(xy, np.float64)[None])[0]
        best = free[np.argmin(((free - goal) ** 2).sum(axis=1))]
        wx, wy = grid.cell_to_world(best[None])[0]
        return float(wx), float(wy)

    def _blocked_after(self, path: np.ndarray) -> float | None:
        """Arc length where the robot would touch a blocker on `path`, None when none does."""
        if not self.blockers or len(path) < 2:
            return None
        seg = np.diff(path, axis=0)
        s = np.r_[0.0, np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))]
        q = np.arange(0.0, s[-1] + 0.05, 0.05)
        pts = np.column_stack([np.interp(q, s, path[:, 0]), np.interp(q, s, path[:, 1])])
        hit = self._in_blocker(pts)
        if not hit.any():
            return None
        return float(q[max(int(np.argmax(hit)) - 1, 0)])

    def _in_blocker(self, xy: np.ndarray) -> np.ndarray:
        half = self.config.robot.width_m / 2
        hit = np.zeros(len(xy), bool)
        for b in self.blockers:
            if b.t_s <= self.body.t:
                hit |= np.hypot(xy[:, 0] - b.x, xy[:, 1] - b.y) < b.radius_m + half
        return hit

    def _play(self, drive: Drive) -> None:
        self._drive = drive
        seg = np.diff(drive.poses[:, :2], axis=0)
        self._drive_s = np.r_[0.0, np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))]
        self._marks_done = 0
        self._failed_at = (drive.poses[-1, 3] + self.config.robot.stuck_timeout_s
                           if drive.reason == "blocked" else math.inf)

    def status(self) -> NavStatus:
        return self._status

    def progress(self) -> NavProgress:
        if self._drive is None:
            return NavProgress()
        done = float(np.interp(self.body.t, self._drive.poses[:, 3], self._drive_s))
        return NavProgress(distance_remaining_m=float(self._drive_s[-1] - done))

    def cancel(self) -> None:
        self._stop_where_it_is()
        self._status = NavStatus.IDLE

    def drive(self, linear_m_s: float, angular_rad_s: float) -> None:
        if self._drive is not None and (linear_m_s or angular_rad_s):
            self.cancel()  # the operator overrides autonomy
        stopping = self._velocity != (0.0, 0.0) and not (linear_m_s or angular_rad_s)
        self._velocity = (float(linear_m_s), float(angular_rad_s))
        if stopping and self._teleop_since_cloud > 0:  # where it stopped, the LiDAR sees
            self._teleop_since_cloud = 0.0
            self.cloud_here()

    def clear_local_map(self) -> None:
        self.cleared_maps += 1  # the simulated stack plans on the truth: nothing to clear

    def _stop_where_it_is(self) -> None:
        """Ends the drive being played at the current time (the robot stops at once)."""
        if self._drive is None:
            return
        drive, t = self._drive, self.body.t
        poses = drive.poses
        self.body.odometer_m += float(np.interp(t, poses[:, 3], self._drive_s))
        self.body.pose = self._drive_pose(t)
        x, y, yaw = self.body.pose
        self.trajectory += [(p[3], p[0], p[1], p[2]) for p in poses[1:] if p[3] < t]
        self.trajectory.append((t, x, y, float(yaw)))
        self._drive = None
        self.cloud_here()

    # --- the simulation ------------------------------------------------------------------
    def next_event(self) -> float:
        """When something next happens by itself (inf: nothing)."""
        t = [self._scan_end] if self._scan_end > self.body.t else []
        if self._drive is not None:
            marks = self._drive.lidar_poses[self._marks_done:, 3]
            t += [float(marks[0])] if len(marks) else [float(self._drive.poses[-1, 3])]
        if self._status is NavStatus.ACCEPTED and self._failed_at > self.body.t:
            t.append(self._failed_at)
        if self._velocity != (0.0, 0.0):
            t.append(self.body.t + TELEOP_STEP_S)
        if self.operator is not None:
            t.append(self.operator.next_change(self.body.t))
        return min(t, default=math.inf)

    def advance_to(self, t: float) -> None:
        """Moves the clock to t: the drive being played, teleop motion, clouds on the way."""
        t = max(float(t), self.body.t)
        if self._drive is not None:
            self._play_until(t)
        if self._velocity != (0.0, 0.0):
            self._teleop_until(t)
        self.body.t = t
        if self._status is NavStatus.ACCEPTED and t >= self._failed_at:
            self._status, self._failed_at = NavStatus.FAILED, math.inf

    def _play_until(self, t: float) -> None:
        drive = self._drive
        marks = drive.lidar_poses
        while self._marks_done < len(marks) and marks[self._marks_done, 3] <= t:
            i = self._marks_done
            self.body.t = float(marks[i, 3])
            self._cloud(marks[i, :3], drive.lidar_estimated[i], self.body.t)
            self._marks_done += 1
        if t >= drive.poses[-1, 3]:  # the end of the drive
            self.body.commit(drive)
            self.trajectory += [(p[3], p[0], p[1], p[2]) for p in drive.poses[1:]]
            self._drive = None
            if drive.reason == "reached" and not self._holding:
                self._status = NavStatus.REACHED

    def _teleop_until(self, t: float) -> None:
        v, w = self._velocity
        spacing = self.config.nbs.lidar_spacing_m
        while self.body.t < t - 1e-9:
            dt = min(TELEOP_STEP_S, t - self.body.t)
            x, y, yaw = self.body.pose
            yaw_new = (yaw + w * dt + math.pi) % (2 * math.pi) - math.pi
            nxt = np.array([[x + v * dt * math.cos(yaw), y + v * dt * math.sin(yaw)]])
            cell = self.body.grid.world_to_cell(nxt)
            free = (self.body.grid.contains(cell)[0] and
                    self.body.grid.data[cell[0, 1], cell[0, 0]] == FREE and
                    not self._in_blocker(nxt)[0])
            step = abs(v) * dt if free else 0.0
            if free:
                x, y = nxt[0]
            self.body.pose = np.array([x, y, yaw_new])
            self.body.t += dt
            self.body.odometer_m += step
            self._teleop_since_cloud += step
            self.trajectory.append((self.body.t, x, y, yaw_new))
            if self._teleop_since_cloud >= spacing:
                self._teleop_since_cloud = 0.0
                self.cloud_here()
