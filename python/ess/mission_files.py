"""What every mission folder holds besides the journal, written the same way by the
simulated mission (ess.sim.mission) and the robot (ess.ros.robot)."""

from __future__ import annotations

from pathlib import Path

from ess.fileio import atomic_path


def write_models(phase, out: Path) -> None:
    """static.bt (the approximated TLS scans) and dynamic.bt (the LiDAR's model)."""
    phase.static.write(Path(out) / "static.bt")
    phase.dynamic_model().write(Path(out) / "dynamic.bt")


def write_trajectory(rows, path: Path) -> None:
    """trajectory.csv: t, x, y, yaw per row (seconds, metres, radians)."""
    with atomic_path(path) as tmp:
        lines = ["t,x,y,yaw"] + [f"{t:.2f},{x:.3f},{y:.3f},{yaw:.4f}" for t, x, y, yaw in rows]
        tmp.write_text("\n".join(lines) + "\n")
