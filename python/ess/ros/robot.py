"""`ess robot`: a whole mission on a real (or simulated) robot through ROS 2.

The thin loop of the robot, as ess.sim.mission is of the simulator: it waits for the pose,
plans the PK phase from where the robot stands, then runs the controller (ess.control) over
the NBS phase (ess.planning.nbs) with the node's interfaces (ess.ros.node, ess.ros.navigation)
until the experiment is over and the robot stands at the start, or a signal stops it. It
writes the mission folder of `ess simulate`: config.yaml, journal.jsonl, plan/, static.bt,
dynamic.bt, trajectory.csv (believed poses), lidar.laz (the clouds used; .ply with
output.format ply) and mission.png.
There is no tls.laz: the TLS's data stay on the scanner (no link to it, as in the thesis).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ess import checkpoint
from ess.config import Config, config_to_dict, load_config, save_config
from ess.control import Controller, RobotInterfaces, State
from ess.errors import InputError
from ess.journal import read_journal
from ess.mission_files import write_models, write_trajectory
from ess.planning.nbs import NbsPhase
from ess.planning.prior import load_prior
from ess.planning.run_plan import run_plan
from ess.ros.env import require_rclpy
from ess.ros.stop_signals import StopSignals
from ess.sim.clouds import CloudWriter, cloud_path
from ess.sim.mission_plot import plot_mission

STOP_GRACE_S = 1.0  # after a signal: time for the cancel and the zero Twist to go out


class _UsedClouds:
    """The node's CloudSource, writing each used cloud to lidar.laz as it passes; the first
    one's stamp goes into the journal (a replay starts there: the clouds before it never
    reached the node)."""

    def __init__(self, node, ply: CloudWriter, journal):
        self.node, self.ply, self.journal = node, ply, journal
        self.first = True

    def clouds(self):
        out = self.node.clouds()
        for cloud in out:
            if self.first:
                self.first = False
                self.journal.write("first_cloud", stamp_ns=cloud.stamp_ns, t=cloud.t)
            self.ply.append(cloud.points)
        return out


def _spin_for(executor, seconds: float) -> None:
    """Lets the callbacks run for a while (answers and messages still on their way)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)


def _spin_until(executor, done, timeout_s: float, signals: StopSignals) -> bool:
    end = time.monotonic() + timeout_s
    while not done():
        if signals.caught or time.monotonic() > end:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


def run_robot(prior_path: Path | None, out: Path, config: Config | None, seed: int = 0,
              pk_sps: int | None = None, max_sps: int | None = None,
              use_sim_time: bool = False, wait_s: float = 60.0, record: Path | None = None,
              storage: str = "mcap", progress: bool = True, resume: bool = False) -> str:
    """Runs one mission into `out` (new or empty); returns why it stopped. resume: go on
    with the mission in `out` from its last scan (its prior and config.yaml; prior_path and
    config None)."""
    out = Path(out)
    if resume:
        header = checkpoint.read_header(out)
        if header.get("kind") != "ros":
            raise InputError(f"checkpoint of a '{header.get('kind')}' mission (resume it with "
                             "`ess simulate --resume`)", path=out)
        prior_path = Path(header["prior"])
        config = load_config(out / "config.yaml")
    elif out.exists() and any(out.iterdir()):
        raise InputError("mission folder exists and is not empty (choose a new one)", path=out)
    prior = load_prior(prior_path, floor_z=config.planner.floor_z,
                       z_band=tuple(config.planner.z_band))
    rclpy = require_rclpy()
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from ess.ros.navigation import Nav2Navigation
    from ess.ros.node import EssNode, PublishingJournal

    signals = StopSignals()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = EssNode(config, use_sim_time=use_sim_time)
    executor = SingleThreadedExecutor()  # callbacks and steps in turn (node.py)
    executor.add_node(node)
    nav = Nav2Navigation(node, config)
    recorder = None
    try:
        if record is not None:
            recorder = node.record(record, storage)
        if not _spin_until(executor, lambda: node.intake.poses.latest() is not None and
                           node.ros_now_ns() > 0, wait_s, signals):
            if signals.caught:
                return f"stopped by {signals.caught} before the mission started"
            raise InputError(f"no pose within {wait_s:g} s (is the localisation running, "
                             f"and sim time on /clock with --sim-time?)",
                             path=f"topic {config.ros.pose_topic}", field=config.ros.pose_type)
        if resume:  # the journal goes on: what happened since the checkpoint did happen
            journal = PublishingJournal(out / "journal.jsonl", node)
            node.journal = nav.journal = journal
            mission = RobotMission(node, nav, executor, config, journal, out, prior, seed,
                                   prior_path)
            return mission.resume(signals, progress)
        out.mkdir(parents=True, exist_ok=True)  # only now: no folder for a robot never seen
        save_config(config, out / "config.yaml")
        journal = PublishingJournal(out / "journal.jsonl", node)
        node.journal = nav.journal = journal
        x, y, _ = node.pose()
        journal.write("setup", seed=seed, prior=str(prior_path), resolution=prior.resolution,
                      floor_z=prior.floor_z, start=[x, y], config=config_to_dict(config))
        mission = RobotMission(node, nav, executor, config, journal, out, prior, seed,
                               prior_path)
        return mission.run(pk_sps, max_sps, signals, progress)
    finally:
        signals.restore()
        if recorder is not None:
            recorder.close()
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


class RobotMission:
    """The controller over the node, ticked by the executor; outputs at the end."""

    def __init__(self, node, nav, executor, config: Config, journal, out: Path, prior,
                 seed: int, prior_path: Path):
        self.node, self.nav, self.executor = node, nav, executor
        self.config, self.journal, self.out, self.prior = config, journal, out, prior
        self.prior_path = Path(prior_path)
        self.rng = np.random.default_rng(seed)
        self.lidar_cloud: CloudWriter | None = None
        self.controller = None
        self._state = None
        self._scans = 0
        self._models_at = -math.inf
        self._timer = None

    def run(self, pk_sps, max_sps, signals: StopSignals, progress: bool) -> str:
        node, config = self.node, self.config
        self.lidar_cloud = CloudWriter(cloud_path(self.out, "lidar", config.output.format),
                                       comment="ESS LiDAR clouds used")
        start = tuple(node.pose()[:2])
        pk, parts = [], None
        sps = config.planner.sps if pk_sps is None else pk_sps
        if sps > 0:
            cfg = replace(config, planner=replace(config.planner, sps=sps))
            result = run_plan(self.prior_path, self.out / "plan", cfg, start=start,
                              progress=progress)
            pk = [(sp.x, sp.y) for sp in result.plan.scanning_positions]
            parts = result.parts
        self.planned = pk  # the controller keeps its own copy to pop from
        phase = NbsPhase(config, self.prior.resolution, self.prior.floor_z, start, self.rng)
        all_sps = config.nbs.max_sps if max_sps is None else max_sps
        if phase.use_parts(parts, pk, all_sps):  # ess replay needs the map to decide again
            self.journal.write("parts", **parts.to_record(), pk=[list(p) for p in pk],
                               max_sps=all_sps)
        self.controller = Controller(self._interfaces(), phase, config, self.journal, pk,
                                     max_sps)
        return self._loop(signals, progress, checkpoint_t=None)

    def resume(self, signals: StopSignals, progress: bool) -> str:
        """Goes on from the checkpoint: the models, plan and controller of the last scan,
        on the robot wherever it stands now. The scan of the checkpoint is waited for
        again (A, the scan-done service or the fixed scan time): nobody knows whether it
        finished while ESS was down."""
        state = checkpoint.load(self.out, {"journal": self.journal, "robot": None})
        self.lidar_cloud, self.planned = state["lidar_cloud"], state["planned"]
        self.node.trajectory = state["trajectory"]
        c = self.controller = state["controller"]
        c.robot = self._interfaces(first_cloud_seen=True)
        self._scans = c.scans
        self.journal.write("resume", scans=c.scans, t=state["t"], state=c.state.value,
                           pid=os.getpid())
        return self._loop(signals, progress, checkpoint_t=state["t"])

    def _interfaces(self, first_cloud_seen: bool = False) -> RobotInterfaces:
        node = self.node
        lidar = _UsedClouds(node, self.lidar_cloud, self.journal)
        lidar.first = not first_cloud_seen
        return RobotInterfaces(navigation=self.nav, scanner=node, lidar=lidar,
                               localisation=node, clock=node, operator=node)

    def _loop(self, signals: StopSignals, progress: bool, checkpoint_t: float | None) -> str:
        """Ticks the controller until the experiment is over or a signal stops it."""
        node, config, c = self.node, self.config, self.controller
        node.controller = c
        self._publish_plan()
        bar = tqdm(total=c.max_sps, initial=c.scans, desc="mission", unit="scan",
                   disable=not progress)
        reason = None
        try:
            _spin_for(self.executor, 0.2)  # the clock as it is after planning
            if checkpoint_t is None:
                node.t0_ns = node.ros_now_ns()  # mission time 0: the first scan starts now
                c.start()
            else:  # the mission clock goes on from the checkpoint
                node.t0_ns = node.ros_now_ns() - int(checkpoint_t * 1e9)
                if c.state is State.SCANNING:
                    node.start_scan(None)
            self._timer = node.create_timer(1.0 / config.ros.step_rate_hz, self._tick,
                                            clock=node.steady_clock)
            while not c.done:
                if signals.caught:
                    reason = self._stop(f"stopped by {signals.caught}")
                    break
                self.executor.spin_once(timeout_sec=0.05)
                bar.set_postfix_str(f"{c.state.value.lower()}, t = {node.now() / 60:.0f} min",
                                    refresh=False)
                bar.update(c.scans - bar.n)
        finally:
            bar.close()
            self._finish()
        return reason or c.over

    # --- every tick ----------------------------------------------------------------------
    def _tick(self) -> None:
        c = self.controller
        if c.done:
            return
        c.step()
        if c.state is not self._state:
            self._state = c.state
            self.node.publish_state(c.state.value)
        if c.scans != self._scans:
            self._scans = c.scans
            self._publish_sps()
            self._checkpoint()
        if self.node.now() - self._models_at >= self.config.ros.model_period_s:
            self._models_at = self.node.now()
            self._publish_models()

    def _checkpoint(self) -> None:
        """After every scan (the static model updated, the next SP chosen): the models, then
        what a resume needs (ess.checkpoint); the ROS side is made again by the resume."""
        c, node = self.controller, self.node
        write_models(c.phase, self.out)
        state = {"controller": c, "planned": self.planned, "trajectory": node.trajectory,
                 "lidar_cloud": self.lidar_cloud, "t": node.now()}
        checkpoint.save(self.out, {"kind": "ros", "prior": str(self.prior_path.resolve()),
                                   "scans": c.scans, "t": state["t"]},
                        state, {"journal": self.journal, "robot": c.robot})

    def _stop(self, reason: str) -> str:
        """Stop the robot where it is, let the cancel go out, and say why in the journal."""
        self._timer.cancel()  # no step after this
        self.nav.cancel()
        _spin_for(self.executor, STOP_GRACE_S)
        c = self.controller
        self.journal.write("stop", reason=reason, scans=c.scans, t=self.node.now(),
                           clouds=c.phase.clouds, state=c.state.value)
        self.node.publish_state("STOPPED_BY_SIGNAL")
        return reason

    # --- telling -------------------------------------------------------------------------
    def _publish_plan(self) -> None:
        from ess.ros.messages import occupancy_grid, sp_path

        node, frame = self.node, self.config.ros.map_frame
        stamp = node.get_clock().now().to_msg()
        z = self.prior.floor_z
        node.latched_publish("grid", occupancy_grid(self.prior.grid, frame, stamp, z))
        node.latched_publish("path", sp_path(self.planned, frame, stamp, z))
        self._publish_sps()

    def _publish_sps(self) -> None:
        from ess.ros.messages import sp_markers

        visited = [(x, y) for x, y, _ in self.controller.phase.scans]
        node = self.node
        node.latched_publish("markers", sp_markers(
            self.planned, visited, self.config.ros.map_frame, node.get_clock().now().to_msg(),
            self.prior.floor_z))

    def _publish_models(self) -> None:
        phase = self.controller.phase
        self.node.latched_publish("dynamic", self.node.model_cloud(
            phase.dynamic_model().occupied_centers()))
        self.node.latched_publish("static", self.node.model_cloud(
            phase.static.occupied_centers()))

    # --- the end ---------------------------------------------------------------------------
    def _finish(self) -> None:
        node, out = self.node, self.out
        checkpoint.wait(out)  # the last checkpoint on disk before the files are closed
        _spin_for(self.executor, STOP_GRACE_S / 2)  # the poses still on their way
        last = node.intake.poses.latest()
        if last is not None:
            node.trajectory.append((node.now(), last[0], last[1], last[3]))
        if self.controller is not None:
            write_models(self.controller.phase, out)
        if self.lidar_cloud is not None:
            self.lidar_cloud.close()
        write_trajectory(node.trajectory, out / "trajectory.csv")
        self.journal.close()
        events = read_journal(out / "journal.jsonl")
        scans = sum(e["event"] == "scan" for e in events)
        route = np.array([r[1:3] for r in node.trajectory]).reshape(-1, 2)
        start = events[0]["start"] if events and events[0]["event"] == "setup" else route[0]
        plot_mission(self.prior.grid, route, events, tuple(start), out / "mission.png",
                     title=f"{Path(self.prior.source).name}: {scans} scans, "
                           f"{node.now() / 60:.0f} min (robot)")
        if self.controller is not None and self.controller.done:
            checkpoint.remove(out)  # over: nothing to resume (a signal keeps it)
