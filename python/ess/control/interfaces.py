"""What the mission needs from the world, as small interfaces (§3.5).

The controller only talks to these; the simulator (ess.sim.sim_robot) and the ROS 2 node
(ess.ros) each implement them. All of them are polled: the controller never blocks, so a
ROS executor or the simulator's clock can drive it one `step()` at a time.

Poses are (x, y, yaw) in the map frame, metres and radians; times are seconds on the
mission clock (simulated or wall).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


class NavStatus(enum.Enum):
    """The navigation's answer about the goal it was last sent (Nav2's action states)."""

    IDLE = "idle"  # no goal, or the last one cancelled and the robot stopped
    PENDING = "pending"  # sent, not yet accepted or rejected
    ACCEPTED = "accepted"  # accepted: the robot is on its way
    REJECTED = "rejected"  # refused before any motion
    REACHED = "reached"  # succeeded
    FAILED = "failed"  # aborted: the stack gave up (stuck, no path, recoveries spent)


@dataclass
class NavProgress:
    """The navigation's latest feedback (Nav2 NavigateToPose feedback)."""

    distance_remaining_m: float = float("nan")
    recoveries: int = 0


class Navigation(Protocol):
    def send_goal(self, x: float, y: float) -> None:
        """Drive to (x, y); status() says what became of it."""

    def status(self) -> NavStatus: ...

    def progress(self) -> NavProgress: ...

    def cancel(self) -> None:
        """Give up the current goal and stop; status() is IDLE once the robot stands."""

    def drive(self, linear_m_s: float, angular_rad_s: float) -> None:
        """A teleop velocity command, above autonomy (0, 0 stops)."""

    def clear_local_map(self) -> None:
        """Clear the navigation's local costmap (dynamic objects, noise)."""


class Scanner(Protocol):
    """The TLS: a scan is started, and finishes minutes later."""

    def start_scan(self, position: tuple[float, float, float]) -> dict | None:
        """Start a scan at the believed sensor position (x, y, z); returns extra fields for
        the journal's scan line (the simulator: the true position), or None."""

    def scan_finished(self) -> bool:
        """True once the scan started last is done (the operator's A counts too)."""


@dataclass
class Cloud:
    """A LiDAR cloud in the map frame with the sensor pose (x, y, z, yaw) it was taken from."""

    points: np.ndarray  # (N, 3)
    sensor_pose: np.ndarray  # (4,)
    t: float = 0.0
    stamp_ns: int = 0  # the message's own time stamp (ROS), 0 when there is none


class CloudSource(Protocol):
    def clouds(self) -> list[Cloud]:
        """The clouds that arrived since the last call (may be none; the node drops clouds
        it cannot keep up with)."""


class PoseSource(Protocol):
    def pose(self) -> np.ndarray:
        """(x, y, yaw) where the robot believes it is (its localisation)."""


class Clock(Protocol):
    def now(self) -> float: ...


@dataclass
class Joy:
    """sensor_msgs/Joy as plain arrays."""

    axes: list[float] = field(default_factory=list)
    buttons: list[int] = field(default_factory=list)


class OperatorInput(Protocol):
    def joy(self) -> Joy | None:
        """The game pad's latest state, or None when there is no game pad."""


@dataclass
class RobotInterfaces:
    """Everything the controller talks to, in one place."""

    navigation: Navigation
    scanner: Scanner
    lidar: CloudSource
    localisation: PoseSource
    clock: Clock
    operator: OperatorInput
