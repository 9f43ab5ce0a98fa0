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

Faults (`faults:`, ess.sim.faults) and people (`people:`, ess.sim.people) are played here
too; each fault writes a `fault` line into `self.journal` when the mission has set one (the
lines are also kept in `fault_log`). Without either configured nothing of them runs and no
random number is drawn for them: the mission is the one without them, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ess.config import Config
from ess.control.interfaces import Cloud, Joy, NavProgress, NavStatus
from ess.control.teleop import Teleop
from ess.keys import add_keys, coord_to_key, pack_keys, pack_point_keys
from ess.planning.grid2d import FREE, OCCUPIED
from ess.pointcloud import downsample, finite_rows
from ess.sim.clouds import CloudWriter
from ess.sim.faults import Faults
from ess.sim.ground_truth import GroundTruth
from ess.sim.lidar import LidarModel
from ess.sim.operator_script import ScriptedOperator
from ess.sim.people import People
from ess.sim.robot import Drive, Robot
from ess.sim.tls import TlsModel

TELEOP_STEP_S = 0.1  # integration step of teleop driving
FAULT_HORIZON_S = 4 * 3600.0  # random faults are drawn up to the time budget + this
ABORT_MIN_S = 1.0  # an aborted goal that had no drive (held at a blocked one) fails after
OPERATOR_PATH_POSES = 80  # the robot's recent poses the operator follows along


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
                 tls_cloud: CloudWriter | None = None, lidar_cloud: CloudWriter | None = None,
                 blockers: Sequence[Blocker] = ()):
        self.truth, self.config, self.rng = truth, config, rng
        noise = (config.robot.pose_noise_xy_m, math.radians(config.robot.pose_noise_yaw_deg))
        self.body = Robot(truth, config.robot, truth.start_xy, pose_noise=noise, rng=rng)
        self.lidar_model, self.tls_model = LidarModel(config.lidar), TlsModel(config.tls)
        self.tls_cloud, self.lidar_cloud = tls_cloud, lidar_cloud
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
        self.journal = None  # the mission's, for the fault lines (None: kept in fault_log)
        self.fault_log: list[dict] = []  # every fault injected, as its journal line
        self._journalled = 0  # fault_log[:_journalled] are in the journal
        self.faults: Faults | None = None
        self.people: People | None = None
        self._teleop: Teleop | None = None  # the pad of the teleop fault
        self.objects = np.zeros((0, 5))  # cylinders a fault put into the hall (blocked goals)
        # LiDAR points that ended on people or such objects, and the voxels they fell in
        # (sorted packed keys, true positions): what the eraser has to clear again.
        self.occluder_points = 0
        self.occluder_keys = np.zeros(0, np.int64)
        self._goal: tuple[float, float] | None = None  # the true goal being driven to
        self._goal_believed = (math.nan, math.nan)  # ... and where the robot believes it is
        self._abort_at = self._stall_at = math.inf  # a goal's abort, a drive's stall
        self._stall_until = -math.inf  # the robot cannot move before this
        self._stall_remaining = math.nan  # the distance left when it stalled
        self._faults_until = -math.inf  # the scheduled faults up to here are played
        if config.faults.enabled or config.people.enabled:
            try:  # children of the mission's seed: its own stream stays as it was
                fault_rng, people_rng = rng.spawn(2)
            except (AttributeError, TypeError, ValueError):
                fault_rng, people_rng = np.random.default_rng(0), np.random.default_rng(1)
            if config.faults.enabled:
                self.faults = Faults(config.faults, fault_rng,
                                     config.nbs.time_budget_s + FAULT_HORIZON_S)
                self._teleop = Teleop(config.teleop)
            if config.people.enabled:
                self.people = People(config.people, truth.grid, truth.start_xy, truth.floor_z,
                                     people_rng)
        self.cloud_here()  # the LiDAR runs from the start

    # --- Clock, PoseSource, OperatorInput --------------------------------------------------
    def now(self) -> float:
        return self.body.t

    def pose(self) -> np.ndarray:
        pose = self.body.estimate(np.r_[self.true_pose(), self.body.t][None])[0, :3]
        if self.faults is not None:
            pose += self.faults.pose_offset(self.body.t)[[0, 1, 3]]
        return pose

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
        if self.faults is None or not self.faults.teleop_events:
            return None if self.operator is None else self.operator.joy()
        # the fault's interventions on the same pad as the script's events
        events = self.faults.teleop_events + list(getattr(self.operator, "events", []))
        return ScriptedOperator(events, self._teleop, self).joy()

    # --- CloudSource ---------------------------------------------------------------------
    def clouds(self) -> list[Cloud]:
        out, self._clouds = self._clouds, []
        return out

    def _cloud(self, true_pose, believed, t: float) -> None:
        """One LiDAR cloud measured at the true pose, registered where the robot believes it
        is (as a mapping stack would)."""
        dz, bad_cloud, occluders, occluder_rng = 0.0, False, None, None
        if self.faults is not None:
            lost, bad_cloud = self.faults.on_cloud(t)
            if lost is not None:  # it never arrives
                if lost == "random":
                    self._fault("lidar_dropout", t, window=False)
                return
            offset = self.faults.pose_offset(t)
            if offset.any():
                believed = np.array(believed[:3], np.float64)
                believed[:2] += offset[:2]
                if offset[3]:
                    believed[2] = (believed[2] + offset[3] + math.pi) % (2 * math.pi) - math.pi
                dz = float(offset[2])
        if self.people is not None or len(self.objects):
            occluders = self._occluders(t, true_pose)
            occluder_rng = self.faults.rng if self.people is None else self.people.rng
        points, origin = self.lidar_model.scan(self.truth, true_pose[:3], self.rng,
                                               reported_pose=believed[:3], occluders=occluders,
                                               occluder_rng=occluder_rng)
        if occluders is not None and len(self.lidar_model.last_occluded):
            seen = self.lidar_model.last_occluded
            self.occluder_points += len(seen)
            keys = pack_keys(coord_to_key(seen, self.truth.resolution))
            self.occluder_keys = add_keys(self.occluder_keys, keys)
        if dz:  # a localisation error in z lifts (or lowers) the registered cloud
            points = points + [0.0, 0.0, dz]
            origin = origin + [0.0, 0.0, dz]
        z = float(origin[2])  # the believed z: without a z fault the true one
        self.localisation.append((t, *true_pose[:2], z - dz, true_pose[2], *believed[:2], z,
                                  believed[2]))
        # Thinned here, once, to the voxel size the NBS phase thins to anyway (a centroid
        # stays in its voxel, so the phase keeps these points as they are): a 230k-point
        # cloud is sorted once, not twice, and lidar.laz holds what the model was built from.
        # Points that are not finite pass on, as a driver would send them: the phase drops
        # and counts them.
        thinned = downsample(points, self.truth.resolution)
        if self.lidar_cloud is not None:
            self.lidar_cloud.append(thinned)
        bad = points[~finite_rows(points)]
        if bad_cloud:
            n = math.ceil(self.config.faults.bad_points.fraction * len(thinned))
            bad = np.vstack([bad, self.faults.bad_points(n)])
            self._fault("bad_points", t, points=n, of=len(thinned))
        self._clouds.append(Cloud(np.vstack([thinned, bad]) if len(bad) else thinned,
                                  np.r_[origin, believed[2]], t))

    def _occluders(self, t: float, true_pose) -> np.ndarray:
        """(M, 5) cylinders the truth does not hold, at time t: objects and people."""
        rows = [self.objects]
        if self.people is not None:
            rows.append(self.people.cylinders(t, self._recent_path(t, true_pose),
                                              float(true_pose[2])))
        return np.vstack(rows)

    def _recent_path(self, t: float, true_pose) -> np.ndarray:
        """(K, 2) the robot's last true positions up to t, oldest first, ending at true_pose."""
        parts = [np.array([r[1:3] for r in self.trajectory[-OPERATOR_PATH_POSES:]
                           if r[0] <= t]).reshape(-1, 2)]
        if self._drive is not None:
            poses = self._drive.poses
            parts.append(poses[poses[:, 3] <= t][-OPERATOR_PATH_POSES:, :2])
        parts.append(np.asarray(true_pose[:2], np.float64)[None])
        return np.vstack(parts)

    # --- faults --------------------------------------------------------------------------
    def _fault(self, kind: str, t: float, **fields) -> None:
        """A fault injected at t: into fault_log, and the journal when there is one."""
        self.fault_log.append({"kind": kind, "t": float(t), **fields})
        self._flush_faults()

    def _flush_faults(self) -> None:
        if self.journal is None:
            return
        for record in self.fault_log[self._journalled:]:
            self.journal.write("fault", **record)
        self._journalled = len(self.fault_log)

    def _block_goal(self, x: float, y: float, number: int) -> None:
        """An object that is not in the twin on the goal: the LiDAR sees it from now on and
        the navigation plans around it (its costmap), so the goal cannot be reached."""
        c = self.config.faults.blocked_goal
        z0 = self.truth.floor_z
        self.objects = np.vstack([self.objects, [x, y, c.radius_m, z0, z0 + c.height_m]])
        grid = self.body.grid
        reach = c.radius_m + self.config.robot.inflation_m
        lo = grid.world_to_cell(np.array([[x - reach, y - reach]]))[0]
        hi = grid.world_to_cell(np.array([[x + reach, y + reach]]))[0]
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, [grid.width - 1, grid.height - 1])
        if (hi >= lo).all():
            cx, cy = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
            centre = grid.cell_to_world(np.stack([cx.ravel(), cy.ravel()], axis=1))
            near = np.hypot(centre[:, 0] - x, centre[:, 1] - y) <= reach
            grid.data[cy.ravel()[near], cx.ravel()[near]] = OCCUPIED
        self._fault("blocked_goal", self.body.t, goal=number, x=x, y=y, radius_m=c.radius_m,
                    height_m=c.height_m)

    def _next_fault_event(self) -> float:
        """When the next fault acts (an abort, a stall, its end, a scheduled one)."""
        t = [e[0] for e in self.faults.schedule if e[0] > self._faults_until]
        if self._status is NavStatus.ACCEPTED:
            t.append(self._abort_at)
            if self._drive is not None:
                t.append(self._stall_at)
        if self._goal is not None and self._stall_until > self.body.t:
            t.append(self._stall_until)
        return min(t, default=math.inf)

    def _fault_events(self, t: float) -> None:
        """Plays the faults due at t (the clock is there)."""
        for when, kind, fields in self.faults.due(self._faults_until, t):
            self._fault(kind, when, **fields)
            if (kind == "localisation_jump" and self._goal is not None
                    and self._status is NavStatus.ACCEPTED and t >= self._stall_until):
                # the stack follows its belief: the goal it drives to moves with the jump
                self._stop_where_it_is()
                dx, dy = self.faults.pose_offset(t)[:2]
                bx, by = self._goal_believed
                self._goal = (bx - float(dx), by - float(dy))
                self._start_drive(*self._goal)
        self._faults_until = max(self._faults_until, t)
        if t >= self._abort_at:
            self._abort_at = math.inf
            if self._status is NavStatus.ACCEPTED:  # the stack gives the goal up
                self._stop_where_it_is()
                self._status, self._failed_at, self._stall_at = (NavStatus.FAILED, math.inf,
                                                                 math.inf)
                self._fault("nav_abort", t, goal=self.faults.goals, x=self._goal[0],
                            y=self._goal[1])
        if t >= self._stall_at:
            self._stall_at = math.inf
            if self._drive is not None and self._status is NavStatus.ACCEPTED:
                c = self.config.faults.stuck
                self._stall_remaining = self.progress().distance_remaining_m
                self._stop_where_it_is()
                self._stall_until = t + c.for_s
                self._failed_at = t + self.config.robot.stuck_timeout_s if c.reported \
                    else math.inf
                self._fault("stuck", t, goal=self.faults.goals, for_s=c.for_s,
                            reported=c.reported)
        if (self._goal is not None and t >= self._stall_until > -math.inf
                and self._drive is None and self._status is NavStatus.ACCEPTED):
            self._stall_until = -math.inf  # free again: on to the goal
            self._failed_at = math.inf
            self._start_drive(*self._goal)

    def cloud_here(self) -> None:
        self._cloud(self.body.pose, self.pose(), self.body.t)

    # --- Scanner -------------------------------------------------------------------------
    def start_scan(self, position) -> dict:
        """A TLS scan from where the robot truly stands (the scans are registered to each
        other afterwards, so their points stay where they were measured)."""
        x, y = self.body.xy
        z = self.truth.floor_z + self.config.tls.height_m
        if self.faults is not None and self.faults.on_scan():  # it never reports its end
            self._fault("scan_hang", self.body.t, scan=self.faults.scans)
            self.tls_scans += 1
            self._scan_end = math.inf  # and its data never arrive either
            return {"x_true": x, "y_true": y, "points": 0}
        points, ids = self.tls_model.scan(self.truth, (x, y, z), self.rng)
        if self.tls_cloud is not None:
            self.tls_cloud.append(points, ids, scan=self.tls_scans)
        self.tls_scans += 1
        if len(points):  # the gathered TLS data, as the voxels its points fall in
            self.tls_keys = add_keys(self.tls_keys,
                                     pack_point_keys(points, self.truth.resolution))
        self._scan_end = self.body.t + self.config.tls.scan_duration_s
        return {"x_true": x, "y_true": y, "points": len(points)}

    def scan_finished(self) -> bool:
        return self.body.t >= self._scan_end

    # --- Navigation ----------------------------------------------------------------------
    def send_goal(self, x: float, y: float) -> None:
        self._stop_where_it_is()
        if self.faults is not None:
            self._abort_at = self._stall_at = math.inf
            self._goal_believed = (float(x), float(y))
            if math.isfinite(x) and math.isfinite(y):  # the goal is where it believes it is
                dx, dy = self.faults.pose_offset(self.body.t)[:2]
                x, y = float(x - dx), float(y - dy)
        cell = self.body.grid.world_to_cell(np.array([[x, y]], np.float64))
        if not (math.isfinite(x) and math.isfinite(y) and self.body.grid.contains(cell)[0]):
            self._status = NavStatus.REJECTED
            return
        if self.faults is None:
            self._start_drive(x, y)
            return
        goal = self.faults.on_goal()
        if goal.blocked:
            self._block_goal(x, y, goal.number)
        self._goal = (x, y)
        if self.body.t < self._stall_until:  # stuck: accepted, but it cannot move
            self._status = NavStatus.ACCEPTED
            self._stall_remaining = math.dist(self.body.xy, (x, y))
            self._failed_at = (self.body.t + self.config.robot.stuck_timeout_s
                               if self.config.faults.stuck.reported else math.inf)
        else:
            self._start_drive(x, y)
        duration = self._drive.duration_s if self._drive is not None else 0.0
        if goal.abort_at is not None:
            self._abort_at = self.body.t + goal.abort_at * max(duration, ABORT_MIN_S)
        if goal.stuck_at is not None and self._drive is not None:
            self._stall_at = self.body.t + goal.stuck_at * duration

    def _start_drive(self, x: float, y: float) -> None:
        """Plans the drive to the true goal (x, y) and plays it (see the module doc)."""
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
            if self._status is NavStatus.ACCEPTED and self.body.t < self._stall_until:
                return NavProgress(distance_remaining_m=self._stall_remaining)
            return NavProgress()
        done = float(np.interp(self.body.t, self._drive.poses[:, 3], self._drive_s))
        return NavProgress(distance_remaining_m=float(self._drive_s[-1] - done))

    def cancel(self) -> None:
        self._stop_where_it_is()
        self._status = NavStatus.IDLE
        self._goal, self._abort_at, self._stall_at = None, math.inf, math.inf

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
        if self.faults is not None:
            t += [self._next_fault_event(), self.faults.next_time(self.body.t)]
        return min(t, default=math.inf)

    def advance_to(self, t: float) -> None:
        """Moves the clock to t: the drive being played, teleop motion, clouds on the way,
        and the faults that act on the way, each at its time."""
        t = max(float(t), self.body.t)
        if self.faults is not None:
            self._flush_faults()
            while (due := self._next_fault_event()) <= t:
                self._advance(due)
                self._fault_events(due)
        self._advance(t)

    def _advance(self, t: float) -> None:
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
                    not self._in_blocker(nxt)[0] and self.body.t >= self._stall_until)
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
