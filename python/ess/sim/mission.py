"""A whole ESS mission in the ray-cast simulator (thesis §3.4, §3.5, §4.2).

The thin loop of the mission: the simulated robot (ess.sim.sim_robot) implements the
controller's interfaces, the controller (ess.control) runs Fig. 3.8 over the NBS phase
(ess.planning.nbs), and this module only moves the simulated clock from event to event,
scores the data after every scan and writes the mission folder of DESIGN.md.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ess import checkpoint
from ess.config import Config, save_config
from ess.control import Controller, RobotInterfaces, Teleop
from ess.evaluation.coverage import CoverageRow, append_row, plot_coverage, read_rows
from ess.evaluation.similarity import compare, compare_points
from ess.journal import Journal, read_journal
from ess.keys import centre, unpack_keys
from ess.mission_files import write_localisation, write_models, write_trajectory
from ess.planning.nbs import NbsPhase
from ess.sim.clouds import CloudWriter, cloud_path
from ess.sim.ground_truth import GroundTruth
from ess.sim.mission_plot import plot_mission
from ess.sim.operator_script import JoyEvent, ScriptedOperator
from ess.sim.sim_robot import Blocker, SimRobot

# A mission that has not ended this long after its time budget is stopped: a safety net for
# an operator script that pauses it for good, never the normal end.
OVERTIME_S = 4 * 3600.0


@dataclass
class MissionResult:
    reason: str
    scans: int
    t_s: float


class SimMission:
    """The simulated robot, the NBS phase and the controller of one mission folder."""

    def __init__(self, truth: GroundTruth, config: Config, out_dir: Path, seed: int,
                 pk_sps=(), total_sps: int | None = None,
                 joy_events: list[JoyEvent] | None = None, blockers: list[Blocker] = (),
                 progress: bool = True, parts=None):
        self.truth, self.config, self.out = truth, config, Path(out_dir)
        self.rng = np.random.default_rng(seed)
        self.progress = progress
        self.journal = Journal(self.out / "journal.jsonl")
        out = config.output
        self.robot = SimRobot(truth, config, self.rng,
                              CloudWriter(cloud_path(self.out, "tls", out.format), scans=True,
                                          voxel=out.tls_voxel_m),
                              CloudWriter(cloud_path(self.out, "lidar", out.format)), blockers)
        self.robot.journal = self.journal  # the simulator's own events (faults) go in it too
        if joy_events:
            self.robot.operator = ScriptedOperator(joy_events, Teleop(config.teleop),
                                                   self.robot)
        self.phase = NbsPhase(config, truth.resolution, truth.floor_z, truth.start_xy,
                              self.rng)
        self.phase.use_parts(parts, pk_sps, config.nbs.max_sps if total_sps is None
                             else total_sps)  # §3.4.7: only with part_mode sequential
        self.controller = Controller(self._interfaces(), self.phase, config, self.journal,
                                     pk_sps, total_sps)
        self._scored = (0, 0)  # (scans, static updates) of the last coverage row
        self._started = False
        self._before = None  # the controller's state before the last step
        self._saved = -1  # scans in the last checkpoint (-1: none yet)
        self._coverage_bytes = 0  # coverage.csv's length at the last checkpoint

    def _interfaces(self) -> RobotInterfaces:
        r = self.robot  # the simulated robot plays every part
        return RobotInterfaces(navigation=r, scanner=r, lidar=r, localisation=r, clock=r,
                               operator=r)

    # --- the loop ------------------------------------------------------------------------
    def run(self) -> str:
        """Runs until the controller is done (or nothing can happen any more); a resumed
        mission goes on from its checkpoint."""
        c = self.controller
        bar = tqdm(total=c.max_sps, initial=c.scans, desc="mission", unit="scan",
                   disable=not self.progress)
        if not self._started:
            self._checkpoint()  # killed before its first scan, it starts again
            c.start()
            self._started = True
        reason = None
        limit = c.time_budget_s + OVERTIME_S
        while not c.done:
            self._score()
            self._checkpoint()
            # What it does now; the bar redraws at its own pace (tqdm's mininterval).
            bar.set_postfix_str(f"{c.state.value.lower()}, t = {self.robot.now() / 60:.0f} min",
                                refresh=False)
            bar.update(c.scans - bar.n)
            # A state entered in the last step may already have its answer: ask again now.
            t = self.robot.now() if c.state is not self._before else min(
                self.robot.next_event(), c.next_deadline)
            if math.isinf(t):
                reason = f"stopped in {c.state.value}: nothing left to happen (paused?)"
                break
            if t > limit:
                reason = f"stopped in {c.state.value}: {OVERTIME_S:.0f} s past the time budget"
                break
            self.robot.advance_to(t)
            self._before = c.state
            c.step()
        self._score()
        bar.update(c.scans - bar.n)
        bar.close()
        if reason is not None:
            self.journal.write("stop", reason=reason, scans=c.scans, t=self.robot.now(),
                               clouds=self.phase.clouds)
        return reason or c.over

    # --- checkpoints (ess.checkpoint) ------------------------------------------------------
    def _checkpoint(self) -> None:
        """After every scan (its data gathered, the static model updated, the next SP chosen
        and its coverage row written): the whole mission state, models included. (The .bt
        files are written at the end: a simulated mission's time is not the robot's.)"""
        scans = self.controller.scans
        if scans == self._saved:
            return
        self._saved = scans
        save_checkpoint(self, "robot", scans, self.robot.now())

    @classmethod
    def resume(cls, out_dir: Path, truth: GroundTruth, progress: bool = True) -> SimMission:
        """The mission of out_dir's checkpoint, its files cut back to it."""
        mission = load_checkpoint(out_dir, truth, progress)
        mission.journal.write("resume", scans=mission.controller.scans, t=mission.robot.now(),
                              pid=os.getpid())
        return mission

    def _score(self) -> None:
        """A coverage row after every scan and every static update (Eqs. 3.7, 3.8)."""
        now = (len(self.phase.scans), self.phase.static_updates)
        if now == self._scored or not self.phase.scans:
            return
        self._scored = now
        x, y = self.robot.body.xy
        append_row(self.out / "coverage.csv",
                   coverage_row(self.truth, self.phase, self.robot.tls_keys,
                                self.controller.scan_phase, x, y, self.robot.now()))

    def tls_voxels(self) -> np.ndarray:
        """(M, 3) centres of the voxels the gathered TLS points fall in."""
        return centre(unpack_keys(self.robot.tls_keys), self.truth.resolution)

    # --- output --------------------------------------------------------------------------
    def finish(self, ended: bool = True) -> None:
        """The mission's files; ended: it is over (not stopped by an error), so its
        checkpoint goes (an interrupted one keeps it for --resume)."""
        checkpoint.wait(self.out)  # the last checkpoint on disk before the files close
        write_models(self.phase, self.out)
        self.robot.tls_cloud.close()
        self.robot.lidar_cloud.close()
        trajectory = self.robot.trajectory
        write_trajectory(trajectory, self.out / "trajectory.csv")
        write_localisation(self.robot.localisation, self.out / "localisation.csv")
        csv = self.out / "coverage.csv"
        rows = read_rows(csv) if csv.is_file() else []
        plot_coverage(rows, self.out / "coverage.png", title=f"{self.truth.name}: similarity")
        self.journal.close()
        events = read_journal(self.out / "journal.jsonl")
        scans = sum(e["event"] == "scan" for e in events)
        final = f", TLS data S = {rows[-1].S_tls:.2f}" if rows else ""
        body = self.robot.body
        plot_mission(self.truth.grid, np.array(trajectory)[:, 1:3], events, self.truth.start_xy,
                     self.out / "mission.png",
                     title=f"{self.truth.name}: {scans} scans, {body.odometer_m:.0f} m "
                           f"driven, {body.t / 60:.0f} min{final}")
        if ended:
            checkpoint.remove(self.out)


def coverage_row(truth: GroundTruth, phase: NbsPhase, tls_keys: np.ndarray, scan_phase: str,
                 x: float, y: float, t: float) -> CoverageRow:
    """The similarity scores after the phase's last scan (Eqs. 3.7, 3.8) of both scanners:
    the gathered TLS points (tls_keys: their voxels, packed), the static model and the
    LiDAR's dynamic model."""
    labels = truth.truth
    # The TLS data are points only (no free space): Eq. 3.8's S_M is their score.
    tls = compare_points(centre(unpack_keys(tls_keys), truth.resolution), labels)
    # The phase's snapshots when it has them (the decision's, the static update's).
    static = compare(phase.grid("static", cached_only=True) or phase.static, labels)
    dynamic = compare(phase.grid("dynamic", cached_only=True) or phase.dynamic_model(), labels)
    return CoverageRow(len(phase.scans), scan_phase, x, y, t, tls.S, tls.S_M, static.S,
                       static.S_M, dynamic.S, dynamic.S_M)


def run_mission(truth: GroundTruth, out_dir: Path, config: Config, pk_sps: list,
                total_sps: int, seed: int, progress: bool = True,
                joy_events: list[JoyEvent] | None = None,
                blockers: list[Blocker] = (), parts=None) -> str:
    """Runs a mission into out_dir (config.yaml first, then everything as it happens);
    returns why it stopped. parts: the PK phase's division (ess.planning.division.PartMap),
    used by NBS when planner.part_mode is sequential."""
    out_dir = Path(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    save_config(config, out_dir / "config.yaml")
    mission = SimMission(truth, config, out_dir, seed, pk_sps, total_sps, joy_events,
                         blockers, progress, parts)
    return run_to_end(mission)


def run_to_end(mission) -> str:
    """Runs a (new or resumed) mission and writes its files, also when it stops by an error
    (then its checkpoint stays for --resume)."""
    ended = False
    try:
        reason = mission.run()
        ended = True
        return reason
    finally:
        mission.finish(ended)


def save_checkpoint(mission, kind: str, scans: int, t: float) -> None:
    """The checkpoint of a simulated mission (SimMission, PointMission): coverage.csv's
    length, then the whole mission object; the world is named by its folder."""
    csv = mission.out / "coverage.csv"
    mission._coverage_bytes = csv.stat().st_size if csv.is_file() else 0
    folder = mission.truth.folder  # None: a world made in memory (tests), not resumable
    world = None if folder is None else str(Path(folder).resolve())
    checkpoint.save(mission.out, {"kind": kind, "world": world, "scans": scans, "t": t},
                    mission, {"truth": mission.truth})


def load_checkpoint(out_dir: Path, truth: GroundTruth, progress: bool):
    """The simulated mission of out_dir's checkpoint, its files cut back to it."""
    mission = checkpoint.load(out_dir, {"truth": truth})
    mission.out, mission.progress = Path(out_dir), progress
    csv = mission.out / "coverage.csv"
    if csv.is_file():
        os.truncate(csv, min(mission._coverage_bytes, csv.stat().st_size))
    return mission
