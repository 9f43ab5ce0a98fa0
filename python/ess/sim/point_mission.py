"""§4.2's evaluation program as a mission (`mission.mode: point`).

The thesis tested its algorithm variants "outside of the robotic simulator ... to eliminate the
influence of the robot movement constraints, target reachability, movement uncertainty, and
scanner uncertainty": the scanner is a point robot placed exactly at each SP, the scans are
perfectly aligned, and both scanners (TLS and LiDAR) scan by ray casting from the SP. Here:

- no driving: the scanner is placed at each SP exactly (no pose noise), sensors at their
  heights above the floor; trajectory.csv holds the SPs, nothing between them;
- at each SP one LiDAR revolution, then one TLS scan, both without range noise (no scanner
  uncertainty); the LiDAR gives clouds only there, none on the way;
- the NBS decisions are NbsPhase's, as in the robot mode (same sampling, gain, threshold,
  return and part rules), with the candidates checked only for being known free: a point
  robot has no footprint, so the obstacles are not inflated (robot.inflation_radius_m 0);
  a candidate must still lie on a free cell of the LiDAR's 2D grid connected to the
  scanner's cell (the planner's own rule), and the operator filter is off (nobody walks
  behind a scanner that is carried);
- time is the scans' duration only (tls.scan_duration_s each; the LiDAR's revolution takes
  place during the TLS scan);
- the mission folder is the robot mode's (journal.jsonl, coverage.csv with the scores of
  both scanners, static.bt, dynamic.bt, tls.laz, lidar.laz, trajectory.csv, mission.png),
  so the same evaluation reads it.

Why a small loop of its own rather than a SimRobot variant under the controller: every
state of Fig. 3.8 past SCANNING is about driving (goals, reach timeouts, stuck, checkpoints,
teleop), and the controller takes the LiDAR's clouds as the robot moves. A point robot would
need a navigation that "arrives" at once, a clock that jumps and clouds that appear only at
SPs -- the controller's timing bent to mean nothing. The loop here is place, scan with both
scanners, decide, repeat, and it reuses what carries the algorithm: NbsPhase (decisions,
parts), the sensor models and the mission files.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ess import checkpoint
from ess.config import Config, save_config
from ess.evaluation.coverage import append_row, plot_coverage, read_rows
from ess.journal import Journal, read_journal
from ess.keys import add_keys, coord_to_key, pack_keys
from ess.mission_files import write_models, write_trajectory
from ess.planning.nbs import NbsPhase
from ess.pointcloud import downsample
from ess.sim.clouds import CloudWriter, cloud_path
from ess.sim.ground_truth import GroundTruth
from ess.sim.lidar import LidarModel
from ess.sim.mission import coverage_row, load_checkpoint, run_to_end, save_checkpoint
from ess.sim.mission_plot import plot_mission
from ess.sim.tls import TlsModel

# What the point robot changes in the NBS phase's config (see the module doc), journalled.
POINT_ROBOT = {"robot.inflation_radius_m": 0.0, "nbs.operator_filter": False}


def point_config(config: Config) -> Config:
    """The config the NBS phase of a point robot runs with (POINT_ROBOT applied)."""
    return replace(config, robot=replace(config.robot, inflation_radius_m=0.0),
                   nbs=replace(config.nbs, operator_filter=False))


class PointMission:
    """One §4.2 mission: SPs in order, both scanners at each, NBS decisions between."""

    def __init__(self, truth: GroundTruth, config: Config, out_dir: Path, seed: int,
                 pk_sps=(), total_sps: int | None = None, progress: bool = True, parts=None):
        self.truth, self.config, self.out = truth, config, Path(out_dir)
        self.progress = progress
        self.rng = np.random.default_rng(seed)  # the NBS sampling's only randomness
        self.journal = Journal(self.out / "journal.jsonl")
        self.tls_model, self.lidar_model = TlsModel(config.tls), LidarModel(config.lidar)
        out = config.output
        self.tls_cloud = CloudWriter(cloud_path(self.out, "tls", out.format), scans=True,
                                     voxel=out.tls_voxel_m)
        self.lidar_cloud = CloudWriter(cloud_path(self.out, "lidar", out.format))
        self.phase = NbsPhase(point_config(config), truth.resolution, truth.floor_z,
                              truth.start_xy, self.rng)
        self.pk = [(float(x), float(y)) for x, y in pk_sps]  # PK SPs not yet scanned
        self.max_sps = config.nbs.max_sps if total_sps is None else int(total_sps)
        self.phase.use_parts(parts, self.pk, self.max_sps)
        self.here = tuple(float(v) for v in truth.start_xy)  # where the scanner stands
        self.t = 0.0
        self.scans = self.lidar_scans = 0
        self.tls_keys = np.zeros(0, np.int64)  # sorted packed keys of the TLS points' voxels
        self.trajectory: list[tuple[float, float, float, float]] = []  # (t, x, y, yaw) per SP
        self.over: str | None = None
        self._started = False
        self._coverage_bytes = 0  # coverage.csv's length at the last checkpoint

    # --- the loop ------------------------------------------------------------------------
    def run(self) -> str:
        """Scans until the SP limit, the time budget or the NBS phase ends; returns why. A
        resumed mission goes on after the scan of its checkpoint."""
        if not self._started:
            self._checkpoint()  # killed before its first scan, it starts again
            self.journal.write("start", pk_sps=len(self.pk), total_sps=self.max_sps, t=0.0,
                               mode="point", point_robot=POINT_ROBOT)
            self._journal_parts()
            # The plan's first SP comes first whatever its part (the start, with first:
            # start); without prior knowledge the first scan is at the start (§3.4.1).
            target = (*self.pk.pop(0), "PK", 0) if self.pk else (*self.here, "NBS", 0)
            self._started = True
        else:
            target = self._next()
        with tqdm(total=self.max_sps, initial=self.scans, desc="point mission", unit="scan",
                  disable=not self.progress) as bar:
            while target is not None:
                self._scan_at(*target)
                self._checkpoint()
                bar.update(1)
                target = self._next()
        self.journal.write("stop", reason=self.over, scans=self.scans, t=self.t,
                           clouds=self.phase.clouds, lidar_scans=self.lidar_scans,
                           dropped_points=self.phase.dropped_points,
                           erased_voxels=self.phase.erased_voxels)
        return self.over

    def _next(self) -> tuple[float, float, str, int] | None:
        """(x, y, phase, gain) of the next SP, or None with self.over set."""
        if self.scans >= self.max_sps:
            self.over = f"reached {self.max_sps} scanning positions"
            return None
        if self.t >= self.config.nbs.time_budget_s:
            self.over = f"time budget of {self.config.nbs.time_budget_s:.0f} s spent"
            return None
        if self.pk and self.phase.pk_due(self.pk[0]):  # a later part's SPs wait (§3.4.7)
            return (*self.pk.pop(0), "PK", 0)
        stats = self.phase.finish_prior()  # the batch after the PK SPs (§3.4.3)
        if stats:
            self.journal.write("static_update", t=self.t, **stats)
        d = self.phase.next_scan(self.here)
        self._journal_parts()
        self.journal.write("decision", action=d.action, reason=d.reason, gain=d.gain,
                           candidates=len(d.candidates), compute_s=d.compute_s, t=self.t,
                           clouds=self.phase.clouds,
                           **({"x": d.target[0], "y": d.target[1]} if d.target else {}))
        if d.action == "scan":
            return (*d.target, "NBS", d.gain)
        if d.action == "next_part":  # the next part's PK SPs, then its NBS
            return self._next()
        if d.action == "return":  # placed at the start, decide again from there (§3.4.6)
            self.here = tuple(float(v) for v in self.truth.start_xy)
            self.journal.write("return", x=self.here[0], y=self.here[1], t=self.t)
            return self._next()
        self.over = d.reason
        return None

    def _scan_at(self, x: float, y: float, phase: str, gain: int) -> None:
        """Both scanners from the SP exactly: one LiDAR revolution, one TLS scan."""
        truth, res = self.truth, self.truth.resolution
        lidar = self.lidar_model.scan(truth, (x, y, 0.0), rng=None)
        cloud = downsample(lidar.points, res)  # as the robot mode thins it, once
        self.lidar_cloud.append(cloud)
        self.lidar_scans += 1
        self.phase.add_cloud(cloud, (*lidar.origin, 0.0))
        z = truth.floor_z + self.config.tls.height_m
        points, ids = self.tls_model.scan(truth, (x, y, z), rng=None)
        self.tls_cloud.append(points, ids, scan=self.scans)
        if len(points):
            self.tls_keys = add_keys(self.tls_keys, pack_keys(coord_to_key(points, res)))
        self.scans += 1
        self.journal.write("scan", index=self.scans, phase=phase, x=x, y=y, z=z, gain=gain,
                           t=self.t, clouds=self.phase.clouds, x_true=x, y_true=y,
                           points=len(points), lidar_points=len(cloud))
        stats = self.phase.add_scan((x, y, z), prior=phase == "PK")
        if stats:
            self.journal.write("static_update", t=self.t, **stats)
        self.trajectory.append((self.t, x, y, 0.0))
        self.here = (x, y)
        self.t += self.config.tls.scan_duration_s
        append_row(self.out / "coverage.csv",
                   coverage_row(truth, self.phase, self.tls_keys, phase, x, y, self.t))

    # --- checkpoints (ess.checkpoint) ------------------------------------------------------
    def _checkpoint(self) -> None:
        """After every scan and its coverage row, before the next decision."""
        save_checkpoint(self, "point", self.scans, self.t)

    @classmethod
    def resume(cls, out_dir: Path, truth: GroundTruth, progress: bool = True) -> PointMission:
        """The mission of out_dir's checkpoint, its files cut back to it."""
        mission = load_checkpoint(out_dir, truth, progress)
        mission.journal.write("resume", scans=mission.scans, t=mission.t, pid=os.getpid())
        return mission

    def _journal_parts(self) -> None:
        for e in self.phase.take_part_events():
            self.journal.write("part", t=self.t, **e)

    # --- output --------------------------------------------------------------------------
    def finish(self, ended: bool = True) -> None:
        """The mission's files; ended: it is over, so its checkpoint goes."""
        checkpoint.wait(self.out)  # the last checkpoint on disk before the files close
        write_models(self.phase, self.out)
        self.tls_cloud.close()
        self.lidar_cloud.close()
        write_trajectory(self.trajectory, self.out / "trajectory.csv")
        csv = self.out / "coverage.csv"
        rows = read_rows(csv) if csv.is_file() else []
        plot_coverage(rows, self.out / "coverage.png",
                      title=f"{self.truth.name}: similarity (point robot)")
        self.journal.close()
        events = read_journal(self.out / "journal.jsonl")
        final = f", TLS data S = {rows[-1].S_tls:.2f}" if rows else ""
        plot_mission(self.truth.grid, np.zeros((0, 2)), events, self.truth.start_xy,
                     self.out / "mission.png", route_label=None,
                     title=f"{self.truth.name}: {self.scans} scans, point robot, "
                           f"{self.t / 60:.0f} min of scanning{final}")
        if ended:
            checkpoint.remove(self.out)


def run_point_mission(truth: GroundTruth, out_dir: Path, config: Config, pk_sps: list,
                      total_sps: int, seed: int, progress: bool = True, parts=None) -> str:
    """A point-robot mission into out_dir (config.yaml first, then everything as it
    happens); returns why it stopped."""
    out_dir = Path(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    save_config(config, out_dir / "config.yaml")
    mission = PointMission(truth, config, out_dir, seed, pk_sps, total_sps, progress, parts)
    return run_to_end(mission)
