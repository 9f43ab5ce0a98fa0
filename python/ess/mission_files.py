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


LOCALISATION_COLUMNS = ["t", "x_true", "y_true", "z_true", "yaw_true", "x", "y", "z", "yaw"]


def write_localisation(rows, path: Path) -> None:
    """localisation.csv: at every LiDAR cloud the true pose and the believed one (x, y, z,
    yaw; what the maps were built from). Only a simulation knows the truth."""
    with atomic_path(path) as tmp:
        lines = [",".join(LOCALISATION_COLUMNS)]
        lines += [f"{r[0]:.3f}," + ",".join(f"{v:.5f}" for v in r[1:]) for r in rows]
        tmp.write_text("\n".join(lines) + "\n")
