"""A frontier-exploration mission in the ray-cast simulator: the §4.1 (Naex) baseline.

The thin loop: the frontier planner (ess.planning.frontier) picks a goal (a floor-plan
frontier first, then, with frontier.volumetric, a floor cell looking at a 3D frontier), the
kinematic Husky (ess.sim.robot) drives there along its Dijkstra path on the truth -- the
same navigation model the ESS mission uses -- with a LiDAR cloud every nbs.lidar_spacing_m
of driving (and where the drive ends) fed to the planner, then the planner picks again. No
TLS scans: the gathered data are the LiDAR points, as in §4.1 where they were read out of
the robot's fine (≈ 2 cm) global map. The time budget is the ESS mission's
(nbs.time_budget_s), so both are compared on equal time; a drive that would overrun it
stops where the budget ends.

The mission folder (DESIGN.md's contract, without the TLS parts):
- config.yaml, journal.jsonl (start, goal, arrived / failed, stop with its reason),
  trajectory.csv, mission.png (the goals reached numbered, the goals given up crossed);
- dynamic.bt: the planner's LiDAR map;
- lidar.laz (.ply with output.format ply, as the other clouds): every LiDAR cloud thinned
  to the map's voxels (first point per voxel, object ids as the simulated LiDAR labels
  them) -- what the map was built from, as in the ESS mission; the raw clouds (~230k
  points every 0.5 m) would be tens of GB on a hall;
- gathered.laz: all LiDAR points thinned to frontier.gathered_voxel_m (the fine map);
- coverage.csv / coverage.png: one row at the start (scan 0: the first cloud) and one per
  reached goal (scan = goals reached so far). The CoverageRow columns are reused
  with these meanings: S_tls / SM_tls = the gathered cloud (Eq. 3.7/3.8 of its points, which
  fall in the same voxels as lidar.laz's), S_static / SM_static = the LiDAR map dynamic.bt,
  phase 'frontier'. The column names stay so one reader serves both missions.
- no tls.laz: there are no TLS scans, and an absent file says so more plainly than an empty
  one (an evaluator takes tls.laz when present, gathered.laz otherwise).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ess.config import Config, save_config
from ess.evaluation.coverage import CoverageRow, append_row, plot_coverage, read_rows
from ess.evaluation.similarity import compare, compare_points
from ess.journal import Journal, read_journal
from ess.keys import centre, coord_to_key, pack_keys, unpack_keys
from ess.mission_files import write_localisation, write_trajectory
from ess.planning.frontier import FrontierPlanner
from ess.pointcloud import downsample
from ess.sim.clouds import CloudWriter, cloud_path
from ess.sim.gathered import VoxelCloud
from ess.sim.ground_truth import GroundTruth
from ess.sim.lidar import LidarModel
from ess.sim.mission_plot import plot_mission
from ess.sim.robot import UNREACHABLE_TIMEOUT_S, Robot


class FrontierMission:
    """The simulated robot, its LiDAR and the frontier planner of one mission folder."""

    def __init__(self, truth: GroundTruth, config: Config, out_dir: Path, seed: int,
                 progress: bool = True):
        self.truth, self.config, self.out = truth, config, Path(out_dir)
        self.rng = np.random.default_rng(seed)
        self.progress = progress
        robot = config.robot
        noise = (robot.pose_noise_xy_m, np.radians(robot.pose_noise_yaw_deg))
        self.body = Robot(truth, robot, truth.start_xy, pose_noise=noise, rng=self.rng)
        self.lidar = LidarModel(config.lidar)
        self.planner = FrontierPlanner(config, truth.resolution, truth.floor_z)
        self.journal = Journal(self.out / "journal.jsonl")
        self.lidar_cloud = CloudWriter(cloud_path(self.out, "lidar", config.output.format),
                                       "ESS frontier mission: LiDAR clouds, one point per map "
                                       "voxel")
        self.gathered = VoxelCloud(config.frontier.gathered_voxel_m)
        self.trajectory = [(0.0, *self.body.pose)]
        self.localisation: list[tuple] = []  # as SimRobot's: true and believed per cloud
        self.believed = self.body.estimate(np.r_[self.body.pose, 0.0][None])[0, :3]
        self.reached = 0
        self._scored = -1  # reached goals at the last coverage row (row 0: at the start)
        self._keys = np.zeros(0, np.int64)  # packed truth-voxel keys of the points so far
        self._new_keys: list[np.ndarray] = []

    def _cloud(self, true_pose, believed) -> None:
        """One LiDAR cloud at the true pose, registered where the robot believes it is."""
        scan, ids = self.lidar.scan_labelled(self.truth, true_pose[:3], self.rng,
                                             reported_pose=believed[:3])
        thin, keep = downsample(scan.points, self.truth.resolution, method="first",
                                return_index=True)
        self.lidar_cloud.append(thin, ids[keep])
        self.gathered.add(scan.points, ids)
        if len(thin):
            self._new_keys.append(pack_keys(coord_to_key(thin, self.truth.resolution)))
        self.planner.add_cloud(thin, np.r_[scan.origin, believed[2]])
        self.believed = np.asarray(believed[:3], np.float64)
        z = float(scan.origin[2])  # no localisation error in z in the simulation
        t = float(true_pose[3]) if len(true_pose) > 3 else self.body.t  # drive rows: x y yaw t
        self.localisation.append((t, *true_pose[:2], z, true_pose[2], *believed[:2], z,
                                  believed[2]))

    # --- the loop --------------------------------------------------------------------------
    def run(self) -> str:
        """Goal after goal until the planner stops; returns why."""
        body, budget = self.body, self.config.nbs.time_budget_s
        self._cloud(body.pose, self.believed)  # the LiDAR runs from the start
        self.journal.write("start", x=body.xy[0], y=body.xy[1], t=body.t, planner="frontier",
                           time_budget_s=budget)
        self._score()  # row 0: what the LiDAR sees from the start
        bar = tqdm(total=round(budget), desc="frontier mission", unit="s",
                   disable=not self.progress)
        goals = 0
        while True:
            bar.update(min(round(body.t), bar.total) - bar.n)
            bar.set_postfix_str(f"{self.reached} goals reached", refresh=False)
            decision = self.planner.next_goal(self.believed[:2], body.t)
            if decision.action == "stop":
                break
            goals += 1
            target = decision.target
            look = {} if decision.look_at is None else dict(
                zip(("look_x", "look_y", "look_z"), decision.look_at, strict=True))
            self.journal.write("goal", index=goals, kind=decision.kind, x=target[0],
                               y=target[1], **look, reward=decision.reward,
                               cost_m=decision.cost_m, frontier_cells=decision.frontier_cells,
                               clusters=len(decision.clusters), t=body.t)
            self._drive(goals, target, budget - body.t)
        bar.update(min(round(body.t), bar.total) - bar.n)
        bar.close()
        self._score()
        self.journal.write("stop", reason=decision.reason, goals=goals, reached=self.reached,
                           t=body.t, clouds=self.planner.clouds, odometer_m=body.odometer_m)
        return decision.reason

    def _drive(self, index: int, target, remaining_s: float) -> None:
        body = self.body
        drive = body.plan_drive(target, self.config.nbs.lidar_spacing_m,
                                time_limit_s=remaining_s)
        if drive is None:  # the truth blocks it: the stack re-plans until it gives up
            body.wait(min(UNREACHABLE_TIMEOUT_S, remaining_s))
            self.planner.failed(target)
            self.journal.write("failed", index=index, x=target[0], y=target[1],
                               reason="unreachable", t=body.t)
            return
        for true, believed in zip(drive.lidar_poses, drive.lidar_estimated, strict=True):
            self._cloud(true, believed)
        body.commit(drive)
        self.trajectory += [(p[3], p[0], p[1], p[2]) for p in drive.poses[1:]]
        if drive.reason != "reached":  # the budget ended on the way
            self.journal.write("failed", index=index, x=target[0], y=target[1],
                               reason=drive.reason, t=body.t)
            return
        self.reached += 1
        gained = self.planner.arrived(target, self.believed[:2])
        x, y = body.xy
        self.journal.write("arrived", index=index, reached=self.reached, x=target[0],
                           y=target[1], x_true=x, y_true=y, new_cells=gained,
                           distance_m=drive.distance_m, t=body.t)
        self._score()

    def _score(self) -> None:
        """A coverage row for the goals reached so far (see the module doc for the columns)."""
        if self._new_keys:
            self._keys = np.unique(np.concatenate([self._keys, *self._new_keys]))
            self._new_keys = []
        if self.reached == self._scored or self.truth.folder is None:
            return
        self._scored = self.reached
        truth = self.truth.truth
        points = compare_points(centre(unpack_keys(self._keys), self.truth.resolution), truth)
        model = compare(self.planner.model(), truth)
        x, y = self.body.xy
        row = CoverageRow(self.reached, "frontier", x, y, self.body.t, points.S, points.S_M,
                          model.S, model.S_M)
        append_row(self.out / "coverage.csv", row)

    # --- output ----------------------------------------------------------------------------
    def finish(self) -> None:
        self.planner.model().write(self.out / "dynamic.bt")
        self.lidar_cloud.close()
        gathered = CloudWriter(cloud_path(self.out, "gathered", self.config.output.format),
                               f"ESS frontier mission: LiDAR points, one per "
                               f"{self.gathered.voxel:g} m voxel")
        try:
            gathered.append(self.gathered.points, self.gathered.object_ids)
        except BaseException:
            gathered.abort()
            raise
        gathered.close()
        write_trajectory(self.trajectory, self.out / "trajectory.csv")
        write_localisation(self.localisation, self.out / "localisation.csv")
        csv = self.out / "coverage.csv"
        rows = read_rows(csv) if csv.is_file() else []
        plot_coverage(rows, self.out / "coverage.png",
                      title=f"{self.truth.name}: frontier exploration, similarity",
                      sources=("gathered LiDAR points", "LiDAR map"),
                      xlabel="Number of goals reached")
        self.journal.close()
        events = read_journal(self.out / "journal.jsonl")
        final = f", gathered S_M = {rows[-1].SM_tls:.2f}" if rows else ""
        body = self.body
        plot_mission(self.truth.grid, np.array(self.trajectory)[:, 1:3], _plot_events(events),
                     self.truth.start_xy, self.out / "mission.png",
                     title=f"{self.truth.name}: frontier, {self.reached} goals, "
                           f"{body.odometer_m:.0f} m driven, {body.t / 60:.0f} min{final}")


def _plot_events(events: list[dict]) -> list[dict]:
    """The journal in mission_plot's terms: a reached goal is a 'scan' of phase 'frontier',
    a failed one 'unreachable'."""
    out = []
    for e in events:
        if e["event"] == "arrived":
            out.append({**e, "event": "scan", "phase": "frontier", "index": e["reached"]})
        elif e["event"] == "failed":
            out.append({**e, "event": "unreachable"})
    return out


def run_frontier_mission(truth: GroundTruth, out_dir: Path, config: Config, seed: int,
                         progress: bool = True) -> str:
    """Runs a frontier mission into out_dir (config.yaml first, then everything as it
    happens); returns why it stopped."""
    out_dir = Path(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    save_config(config, out_dir / "config.yaml")
    mission = FrontierMission(truth, config, out_dir, seed, progress)
    try:
        return mission.run()
    finally:
        mission.finish()
