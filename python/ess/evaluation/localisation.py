"""Localisation error of a simulated mission (§3.6.2, Figs. 4.5 / 4.9 / 4.21): the pose each
LiDAR cloud was registered at (what the robot believed) against where it truly was, from the
mission's localisation.csv. A real robot has no such file: there is no truth to compare."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ess.errors import InputError
from ess.fileio import atomic_path
from ess.mission_files import LOCALISATION_COLUMNS

AXES = ("x", "y", "z", "yaw")


@dataclass(frozen=True)
class LocalisationError:
    t: np.ndarray  # (N,) s
    error: np.ndarray  # (N, 4) believed − true: x, y, z (m), yaw (rad, wrapped to ±π)

    def summary(self) -> dict:
        if not len(self.t):
            return {}
        out = {}
        for i, axis in enumerate(AXES):
            e = np.abs(self.error[:, i])
            out[axis] = {"rms": float(np.sqrt(np.mean(self.error[:, i] ** 2))),
                         "p95": float(np.percentile(e, 95)), "max": float(e.max())}
        return out


def read_localisation(path: str | os.PathLike) -> LocalisationError:
    path = Path(path)
    try:
        with open(path) as f:
            header = f.readline().strip().split(",")
            if header != LOCALISATION_COLUMNS:
                raise InputError(f"expected columns {','.join(LOCALISATION_COLUMNS)}",
                                 path=path, row=1)
            data = np.loadtxt(f, delimiter=",", ndmin=2).reshape(-1, len(header))
    except OSError as err:
        raise InputError(f"cannot read: {err.strerror}", path=path) from None
    except ValueError as err:
        raise InputError(f"not a table of numbers: {err}", path=path) from None
    err = data[:, 5:9] - data[:, 1:5]
    err[:, 3] = (err[:, 3] + np.pi) % (2 * np.pi) - np.pi
    return LocalisationError(data[:, 0], err)


def plot_localisation(loc: LocalisationError, path_png, title: str = "") -> None:
    """Fig. 4.5 style: the error in x, y, z and yaw over the mission."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 6.5), dpi=100, layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    minutes = loc.t / 60.0
    for i, (ax, name) in enumerate(zip(axes, AXES)):
        values = np.degrees(loc.error[:, i]) if name == "yaw" else loc.error[:, i]
        ax.plot(minutes, values, lw=0.8, color="tab:blue")
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_ylabel(f"{name} [{'°' if name == 'yaw' else 'm'}]")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("Mission time [min]")
    axes[0].set_title(title or "Robot estimated position error (believed − true)")
    with atomic_path(path_png) as tmp:
        fig.savefig(tmp, format="png")
