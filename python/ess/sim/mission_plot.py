"""mission.png: what a mission did, drawn on the ground truth's 2D map -- the driven path,
the PK and NBS scanning positions numbered in scan order, goals given up, and the start."""

from __future__ import annotations

import os

import numpy as np
from matplotlib import patheffects
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ess.fileio import atomic_path
from ess.planning.grid2d import FREE, OCCUPIED, Grid2D
from ess.planning.plot import DPI, PATH_COLOUR, map_figure

PHASE_COLOURS = {"PK": "#1f5fbf", "NBS": "#e07b00",  # the shades of coverage.png, darker
                 "frontier": "#2e8b3e"}
PHASE_LABELS = {"PK": "PK scan (order)", "NBS": "NBS scan (order)",
                "frontier": "frontier goal reached (order)"}
CELL_COLOURS = {"free": (255, 255, 255), "obstacle": (90, 90, 90), "unknown": (200, 200, 200)}


def _cells(grid: Grid2D) -> np.ndarray:
    rgb = np.empty(grid.shape + (3,), np.uint8)
    rgb[:] = CELL_COLOURS["unknown"]
    rgb[grid.data == FREE] = CELL_COLOURS["free"]
    rgb[grid.data == OCCUPIED] = CELL_COLOURS["obstacle"]
    return rgb


def plot_mission(grid: Grid2D, trajectory: np.ndarray, events: list[dict],
                 start_xy, path: str | os.PathLike, title: str = "",
                 route_label: str | None = "driven path") -> Figure:
    """Writes the picture to `path` (PNG, atomically); returns its Figure.

    trajectory: (K, 2+) driven x, y; events: the journal's records (scan, unreachable); a
    'scan' of phase 'frontier' is a frontier goal reached; route_label None: no legend entry
    for the path (a point robot drives none)."""
    fig, ax = map_figure(grid, _cells(grid))
    route = np.asarray(trajectory, float)
    if len(route):
        route = route.reshape(len(route), -1)
        ax.plot(route[:, 0], route[:, 1], "-", color=PATH_COLOUR, lw=1.2, zorder=3)
    outline = [patheffects.withStroke(linewidth=2.5, foreground="white")]
    scans = [e for e in events if e.get("event") == "scan"]
    for e in scans:
        colour = PHASE_COLOURS.get(e["phase"], "black")
        x, y = e.get("x_true", e["x"]), e.get("y_true", e["y"])  # on the truth's map
        ax.plot(x, y, "o", ms=6, mfc=colour, mec="white", mew=1.0, zorder=4)
        ax.annotate(str(e["index"]), (x, y), xytext=(4, 4), textcoords="offset points",
                    fontsize=7, fontweight="bold", color=colour, zorder=5, path_effects=outline)
    lost = np.array([[e["x"], e["y"]] for e in events if e.get("event") == "unreachable"])
    if len(lost):
        ax.plot(lost[:, 0], lost[:, 1], "x", ms=8, mew=2.0, color="red", zorder=5)
    ax.plot(*start_xy, "*", ms=15, mfc="gold", mec="black", mew=0.8, zorder=6)
    phases = [p for p in PHASE_COLOURS if any(e["phase"] == p for e in scans)]
    ax.set_title(title or f"mission: {len(scans)} scans", fontsize=11)
    handles = [Patch(facecolor=np.array(c) / 255, edgecolor="0.3", label=name)
               for name, c in CELL_COLOURS.items()]
    if route_label is not None:
        handles += [Line2D([], [], color=PATH_COLOUR, lw=1.2, label=route_label)]
    handles += [Line2D([], [], ls="", marker="o", mfc=PHASE_COLOURS[p], mec="white",
                       label=PHASE_LABELS[p]) for p in phases]
    if len(lost):
        handles.append(Line2D([], [], ls="", marker="x", mew=2.0, color="red",
                              label="goal given up"))
    handles.append(Line2D([], [], ls="", marker="*", ms=12, mfc="gold", mec="black",
                          label="start"))
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 4),
               fontsize=8, frameon=False)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
    return fig
