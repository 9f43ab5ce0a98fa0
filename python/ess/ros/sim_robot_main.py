"""`ess sim-robot WORLD` as one call: load the world, serve it over ROS 2 until told to stop."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ess.config import Config
from ess.errors import InputError
from ess.ros.env import require_rclpy
from ess.ros.stop_signals import StopSignals
from ess.sim.ground_truth import GroundTruth
from ess.sim.operator_script import load_joy_script
from ess.sim.sim_robot import SimRobot


def run_sim_robot(world: Path, config: Config, speed: float = 1.0, seed: int = 0,
                  joy_script: Path | None = None, record: Path | None = None,
                  until_stop: bool = False, duration_s: float | None = None,
                  lidar_layout: str = "xyz", blockers=(), storage: str = "mcap") -> str:
    """Serves the simulated robot until SIGINT/SIGTERM, the mission's `stop` line (with
    until_stop) or duration_s wall seconds; returns why it stopped. blockers: obstacles the
    simulated navigation does not see (ess.sim.sim_robot.Blocker)."""
    if not speed > 0:
        raise InputError(f"expected a positive speed-up, got {speed}", field="--speed")
    events = load_joy_script(joy_script) if joy_script is not None else []
    truth = GroundTruth.load(world)
    rclpy = require_rclpy()
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from ess.ros.bag import BagRecorder
    from ess.ros.messages import recorded_topics
    from ess.ros.sim_node import SimRobotNode

    recorder = None
    if record is not None:
        recorder = BagRecorder(record, storage)
        for topic, msgtype in recorded_topics(config).items():
            recorder.add_topic(topic, msgtype)
    sim = SimRobot(truth, config, np.random.default_rng(seed), blockers=blockers)
    signals = StopSignals()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = SimRobotNode(sim, config, speed, events, lidar_layout, recorder)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    end = time.monotonic() + duration_s if duration_s else float("inf")
    reason = "duration over"
    try:
        while time.monotonic() < end:
            if signals.caught:
                reason = f"stopped by {signals.caught}"
                break
            if until_stop and node.stopped:
                reason = "the mission stopped"
                break
            executor.spin_once(timeout_sec=0.002)
            node.step()
    finally:
        signals.restore()
        if recorder is not None:
            for _ in range(20):  # the last lines of the journal still on their way
                executor.spin_once(timeout_sec=0.01)
            recorder.close()
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return (f"{reason} after {sim.now():.0f} s simulated, {node.scans} scans, "
            f"{sim.cleared_maps} local costmap clears")
