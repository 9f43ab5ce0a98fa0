"""A whole ESS mission in the ray-cast simulator (thesis §3.4, §4.2): PK SPs in order (or a
first scan at the start), then NBS decisions until the SP count, the time budget or the gain
says stop. Writes the mission folder of DESIGN.md as it goes."""

from __future__ import annotations

import logging
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ess.config import Config, save_config
from ess.evaluation.coverage import CoverageRow, append_row, plot_coverage, read_rows
from ess.evaluation.similarity import compare, compare_points
from ess.fileio import atomic_path
from ess.maps import OccupancyMap
from ess.planning.nbs import NbsPlanner
from ess.planning.nbs_core import approximate_static, approximate_static_batch
from ess.sim import KEY_OFFSET, World, pack_keys
from ess.sim.clouds import PlyAppender, downsample
from ess.sim.journal import Journal, read_journal
from ess.sim.lidar import LidarModel
from ess.sim.mission_plot import plot_mission
from ess.sim.robot import Robot
from ess.sim.tls import TlsModel

log = logging.getLogger(__name__)


@dataclass
class MissionState:
    """The models and counters a mission carries from one step to the next."""

    dynamic: OccupancyMap
    static: OccupancyMap
    tls_keys: np.ndarray  # sorted packed keys of the voxels the TLS points fell in so far
    dynamic_stale: bool = False  # clouds inserted lazily since the last update_inner()
    scans: int = 0
    clouds: int = 0
    dropped_points: int = 0
    erased_voxels: int = 0  # occupied voxels the dynamic-object eraser set free
    sps: list = field(default_factory=list)  # (x, y, z) of every scan so far
    believed: np.ndarray | None = None  # (x, y, yaw) the robot believed at its last cloud


def operator_mask(points: np.ndarray, origin, yaw: float, sector_deg: float,
                  distance_m: float) -> np.ndarray:
    """True for points to keep: not in the sector behind the robot closer than distance_m,
    where the operator walks (§3.4.3)."""
    d = points[:, :2] - np.asarray(origin[:2])
    # Bearing of each point relative to straight behind the robot, wrapped to [-180, 180).
    rel = np.degrees(np.arctan2(d[:, 1], d[:, 0])) - math.degrees(yaw) - 180.0
    rel = (rel + 180.0) % 360.0 - 180.0
    near = np.hypot(d[:, 0], d[:, 1]) < distance_m
    return ~(near & (np.abs(rel) <= sector_deg / 2))


class Mission:
    def __init__(self, world: World, config: Config, out_dir: Path, seed: int,
                 progress: bool = True):
        self.world, self.config, self.out = world, config, Path(out_dir)
        self.rng = np.random.default_rng(seed)
        self.progress = progress
        res = world.resolution
        self.state = MissionState(OccupancyMap(res), OccupancyMap(res), np.zeros(0, np.int64))
        self.lidar = LidarModel(config.lidar)
        self.tls = TlsModel(config.tls)
        noise = (config.robot.pose_noise_xy_m, math.radians(config.robot.pose_noise_yaw_deg))
        self.robot = Robot(world, config.robot, world.start_xy, pose_noise=noise, rng=self.rng)
        self.journal = Journal(self.out / "journal.jsonl")
        self.tls_ply = PlyAppender(self.out / "tls.ply")
        self.lidar_ply = PlyAppender(self.out / "lidar.ply")
        self.trajectory = [(0.0, *world.start_xy, 0.0)]
        self._bar = None  # the progress bar while run() runs

    def _doing(self, what: str) -> None:
        """What the mission does now, shown beside the progress bar."""
        if self._bar is not None:
            self._bar.set_postfix_str(what, refresh=True)

    # --- sensing -------------------------------------------------------------------------
    def lidar_cloud(self, pose, believed) -> None:
        """One LiDAR cloud measured at the true pose, inserted where the robot believes it is."""
        nbs = self.config.nbs
        self.state.believed = np.asarray(believed, np.float64)[:3]
        yaw = believed[2]
        points, origin = self.lidar.scan(self.world, pose[:3], self.rng, reported_pose=believed)
        finite = np.isfinite(points).all(axis=1)
        self.state.dropped_points += int((~finite).sum())
        points = points[finite]
        if nbs.operator_filter:
            points = points[operator_mask(points, origin, yaw, nbs.operator_sector_deg,
                                          nbs.operator_distance_m)]
        points = downsample(points, self.world.resolution)
        if len(points) == 0:
            return  # an empty cloud changes nothing
        self.state.clouds += 1
        # The dynamic-object eraser on every n-th cloud, in the same pass as the insertion.
        erase = bool(nbs.eraser_every) and self.state.clouds % nbs.eraser_every == 0
        _, erased = self.state.dynamic.insert_point_cloud_parallel(
            points, origin, self.config.lidar.max_range_m, erase=erase)
        self.state.erased_voxels += erased
        self.state.dynamic_stale = True
        self.lidar_ply.append(points)

    def drive(self, goal) -> bool:
        self._doing(f"driving to ({goal[0]:.1f}, {goal[1]:.1f})")
        drive = self.robot.drive_to(goal, self.config.nbs.lidar_spacing_m,
                                    self.config.nbs.goal_timeout_s)
        for pose, believed in zip(drive.lidar_poses, drive.lidar_estimated):
            self.lidar_cloud(pose, believed)
        self.trajectory += [(p[3], p[0], p[1], p[2]) for p in drive.poses]
        if not drive.reached:
            self.journal.write("unreachable", x=goal[0], y=goal[1], reason=drive.reason,
                               t=self.robot.t)
        return drive.reached

    def believed_pose(self) -> np.ndarray:
        """(x, y, yaw) where the robot believes it stands (its pose plus localisation error)."""
        return self.robot.estimate(np.r_[self.robot.pose, self.robot.t][None])[0, :3]

    def scan(self, phase: str, gain: int) -> None:
        self._doing(f"{phase} scan {self.state.scans + 1}")
        x, y = self.robot.xy
        z = self.world.floor_z + self.config.tls.height_m
        # The TLS scans are registered to each other afterwards (targets, ICP: millimetres),
        # so their points stay where they were measured; the models take the believed pose.
        points, _ = self.tls.scan(self.world, (x, y, z), self.rng)
        self.robot.wait(self.config.tls.scan_duration_s)
        believed = self.believed_pose()
        self.lidar_cloud(self.robot.pose, believed)  # and a LiDAR cloud at every stop
        self.tls_ply.append(points)
        if len(points):  # the gathered TLS data, as the voxels its points fall in
            keys = pack_keys(self.world.keys(points))
            self.state.tls_keys = np.union1d(self.state.tls_keys, keys)
        self.state.scans += 1
        self.state.sps.append((float(believed[0]), float(believed[1]), z))
        self.journal.write("scan", index=self.state.scans, phase=phase, x=x, y=y, z=z,
                           gain=gain, points=len(points), x_believed=float(believed[0]),
                           y_believed=float(believed[1]), t=self.robot.t)

    def tls_voxels(self) -> np.ndarray:
        """(M, 3) centres of the voxels the gathered TLS points fall in."""
        k = self.state.tls_keys
        keys = np.stack([k >> 32, (k >> 16) & 0xFFFF, k & 0xFFFF], axis=1) - KEY_OFFSET
        return (keys + 0.5) * self.world.resolution

    def dynamic_model(self) -> OccupancyMap:
        """The dynamic model, its inner nodes brought up to date for reading."""
        if self.state.dynamic_stale:
            self.state.dynamic.update_inner()
            self.state.dynamic_stale = False
        return self.state.dynamic

    def update_static(self, positions) -> None:
        self._doing("static model")
        dynamic = self.dynamic_model()
        t0 = time.perf_counter()
        if len(positions) == 1:
            stats = approximate_static(self.state.static, dynamic, positions[0],
                                       self.config.tls)
        else:  # all PK SPs at once, on one snapshot of the dynamic model
            stats = approximate_static_batch(self.state.static, dynamic, positions,
                                             self.config.tls)
        self.journal.write("static_update", positions=len(positions),
                           compute_s=time.perf_counter() - t0, **stats)

    def record_coverage(self, phase: str) -> None:
        truth = self.world.truth
        # The TLS data are points only (no free space): Eq. 3.8's S_M is their score.
        tls = compare_points(self.tls_voxels(), truth)
        static = compare(self.state.static, truth)
        x, y = self.robot.xy
        append_row(self.out / "coverage.csv",
                   CoverageRow(self.state.scans, phase, x, y, self.robot.t, tls.S, tls.S_M,
                               static.S, static.S_M))

    # --- phases --------------------------------------------------------------------------
    def run(self, pk_sps: list[tuple[float, float]], total_sps: int) -> str:
        bar = tqdm(total=total_sps, desc="mission", unit="scan", disable=not self.progress)
        self._bar = bar
        self.journal.write("start", x=self.world.start_xy[0], y=self.world.start_xy[1],
                           pk_sps=len(pk_sps), total_sps=total_sps, t=0.0)
        self.lidar_cloud(self.robot.pose, self.believed_pose())
        reason = self._pk(pk_sps, total_sps, bar) or self._nbs(total_sps, bar)
        self.journal.write("stop", reason=reason, scans=self.state.scans, t=self.robot.t,
                           clouds=self.state.clouds, driven_m=self.robot.odometer_m,
                           dropped_points=self.state.dropped_points,
                           erased_voxels=self.state.erased_voxels)
        bar.close()
        self._bar = None
        return reason

    def _pk(self, pk_sps, total_sps, bar) -> str | None:
        if not pk_sps:  # without prior knowledge: a first scan at the start (§3.4.1)
            self.scan("NBS", 0)
            self.update_static([self.state.sps[-1]])
            self.record_coverage("NBS")
            bar.update(1)
            return None
        for x, y in pk_sps[:total_sps]:
            if self.state.scans and not self.drive((x, y)):
                continue  # skipped and recorded; the mission goes on
            self.scan("PK", 0)
            self.record_coverage("PK")
            bar.update(1)
        # The dynamic model is richest now: approximate all PK scans at once (§3.4.3).
        self.update_static(self.state.sps)
        self.record_coverage("PK")
        return None

    def _nbs(self, total_sps, bar) -> str:
        nbs = self.config.nbs
        planner = NbsPlanner(self.config, self.world.floor_z, self.world.start_xy, self.rng)
        returned = False
        while True:
            if self.state.scans >= total_sps:
                return f"reached {total_sps} scanning positions"
            if self.robot.t >= nbs.time_budget_s:
                return f"time budget of {nbs.time_budget_s:.0f} s spent"
            self._doing("next SP")
            t0 = time.perf_counter()
            decision = planner.decide(self.dynamic_model(), self.state.static,
                                      tuple(self.state.believed[:2]))
            self.journal.write("decision", action=decision.action, reason=decision.reason,
                               gain=decision.gain, candidates=len(decision.candidates),
                               compute_s=time.perf_counter() - t0, t=self.robot.t)
            if decision.action == "return":
                self.drive(self.world.start_xy)
                if returned or nbs.after_return == "stop":
                    return f"{decision.reason}; back at the start"
                returned = True  # continue once from the start (§3.4.6)
                continue
            if not self.drive(decision.target):
                planner.rejected.append(decision.target)
                continue
            returned = False
            self.scan("NBS", decision.gain)
            self.update_static([self.state.sps[-1]])
            self.record_coverage("NBS")
            bar.update(1)

    # --- output --------------------------------------------------------------------------
    def finish(self) -> None:
        self.state.static.write(self.out / "static.bt")
        self.dynamic_model().write(self.out / "dynamic.bt")
        self.tls_ply.close()
        self.lidar_ply.close()
        with atomic_path(self.out / "trajectory.csv") as tmp:
            rows = ["t,x,y,yaw"] + [f"{t:.2f},{x:.3f},{y:.3f},{yaw:.4f}"
                                    for t, x, y, yaw in self.trajectory]
            tmp.write_text("\n".join(rows) + "\n")
        csv = self.out / "coverage.csv"
        rows = read_rows(csv) if csv.is_file() else []
        plot_coverage(rows, self.out / "coverage.png", title=f"{self.world.name}: similarity")
        self.journal.close()
        events = read_journal(self.out / "journal.jsonl")
        scans = sum(e["event"] == "scan" for e in events)
        final = f", TLS data S = {rows[-1].S_tls:.2f}" if rows else ""
        plot_mission(self.world.grid, np.array(self.trajectory)[:, 1:3], events,
                     self.world.start_xy, self.out / "mission.png",
                     title=f"{self.world.name}: {scans} scans, {self.robot.odometer_m:.0f} m "
                           f"driven, {self.robot.t / 60:.0f} min{final}")


def run_mission(world: World, out_dir: Path, config: Config, pk_sps: list, total_sps: int,
                seed: int, progress: bool = True) -> str:
    """Runs a mission into out_dir; returns why it stopped."""
    out_dir = Path(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    save_config(config, out_dir / "config.yaml")
    mission = Mission(world, config, out_dir, seed, progress)
    try:
        return mission.run(pk_sps, total_sps)
    finally:
        mission.finish()
