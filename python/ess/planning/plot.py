"""plan.png in the style of thesis Fig. 3.5: scanned/unseen free and occupied cells in four
colours, the numbered SPs in visiting order and the path between them in magenta."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib import patheffects
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ess.fileio import atomic_path
from ess.planning.grid2d import FREE, OCCUPIED, UNKNOWN, Grid2D
from ess.planning.plan import Plan

# Fig. 3.5's classes (RGB); unknown cells (never observed in the prior) are light grey.
COLOURS = {
    "scanned free": (255, 255, 255),
    "unseen free": (220, 40, 40),
    "scanned occupied": (30, 90, 210),
    "unseen occupied": (20, 160, 60),
    "unknown": (200, 200, 200),
}
PATH_COLOUR = "#ff00ff"  # magenta, as in Fig. 3.5
DPI = 160  # 10 in wide -> 1600 px: one 0.1 m cell of a 50 m hall is ~2.6 px
WIDTH_IN = 10.0


def cell_colours(grid: Grid2D, seen: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 picture of the grid: the class colour of every cell."""
    seen = np.asarray(seen, dtype=bool)
    if seen.shape != grid.shape:
        raise ValueError(f"seen: expected shape {grid.shape} (the grid's), got {seen.shape}")
    data = grid.data
    rgb = np.empty(grid.shape + (3,), np.uint8)
    rgb[:] = COLOURS["unknown"]
    for value, name in ((FREE, "free"), (OCCUPIED, "occupied")):
        rgb[(data == value) & seen] = COLOURS[f"scanned {name}"]
        rgb[(data == value) & ~seen] = COLOURS[f"unseen {name}"]
    other = (data != FREE) & (data != OCCUPIED) & (data != UNKNOWN)
    rgb[other] = COLOURS["unknown"]  # any other value: nothing is known about it
    return rgb


def map_figure(grid: Grid2D, rgb: np.ndarray) -> tuple[Figure, object]:
    """A figure showing the (H, W, 3) picture of `grid` in world metres: (figure, axes)."""
    h, w = grid.shape
    res, (ox, oy) = grid.resolution, grid.origin
    extent = (ox, ox + w * res, oy, oy + h * res)
    # Axes ~85 % of the width; the height follows the map, plus room for title and legend.
    height_in = float(np.clip(0.85 * WIDTH_IN * h / max(w, 1) + 1.6, 3.0, 16.0))
    fig = Figure(figsize=(WIDTH_IN, height_in), dpi=DPI, layout="constrained")
    fig.get_layout_engine().set(w_pad=0.1, h_pad=0.1)  # inches of margin around everything
    FigureCanvasAgg(fig)  # no pyplot: no global state, safe in threads and workers
    ax = fig.add_subplot()
    ax.imshow(rgb, extent=extent, origin="lower", interpolation="nearest", aspect="equal")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    return fig, ax


def _start(plan: Plan) -> np.ndarray | None:
    """The robot's start: parameters['start'] if given, else where the driven path begins."""
    start = plan.parameters.get("start") if isinstance(plan.parameters, dict) else None
    if start is not None and np.size(start) == 2:
        return np.asarray(start, dtype=float).reshape(2)
    if len(plan.path_xy):
        return np.asarray(plan.path_xy[0], dtype=float)
    sps = plan.scanning_positions
    return np.array([sps[0].x, sps[0].y]) if sps else None


def _title(plan: Plan) -> str:
    order = ("the thesis' greedy order" if plan.order == "greedy" else
             f"greedy order {plan.greedy_path_length_m:.1f} m")
    return (f"PK plan: {len(plan.scanning_positions)} SPs, coverage {100 * plan.coverage:.1f} %,"
            f" path {plan.path_length_m:.1f} m ({order})")


def plot_plan(plan: Plan, grid: Grid2D, seen: np.ndarray, path: str | Path,
              title: str | None = None, show_candidates: bool = True) -> Figure:
    """Write the plan picture to `path` (PNG, atomically) and return its Figure.

    seen: (H, W) bool, the cells the plan's SPs cover (same shape as grid.data).
    Pixel positions follow ``fig.axes[0].transData`` (no tight bounding box).
    """
    rgb = cell_colours(grid, seen)
    fig, ax = map_figure(grid, rgb)
    ax.set_title(title if title is not None else _title(plan), fontsize=11)

    cand = np.asarray(plan.candidates_xy, dtype=float).reshape(-1, 2)
    if show_candidates and len(cand):
        ax.plot(cand[:, 0], cand[:, 1], ".", color="0.35", ms=2.0, zorder=2)
    route = np.asarray(plan.path_xy, dtype=float).reshape(-1, 2)
    if len(route):
        ax.plot(route[:, 0], route[:, 1], "-", color=PATH_COLOUR, lw=1.6, zorder=3)
    sps = np.array([[sp.x, sp.y] for sp in plan.scanning_positions]).reshape(-1, 2)
    if len(sps):
        ax.plot(sps[:, 0], sps[:, 1], "o", ms=6, mfc="black", mec="white", mew=1.0, zorder=4)
    outline = [patheffects.withStroke(linewidth=2.5, foreground="white")]
    for i, (x, y) in enumerate(sps, start=1):  # numbers = visiting order (Fig. 3.5)
        ax.annotate(str(i), (x, y), xytext=(4, 4), textcoords="offset points", fontsize=8,
                    fontweight="bold", zorder=5, path_effects=outline)
    start = _start(plan)
    if start is not None:
        ax.plot(*start, "*", ms=15, mfc="gold", mec="black", mew=0.8, zorder=6)

    present = {name for name, c in COLOURS.items() if np.all(rgb == c, axis=-1).any()}
    handles = [Patch(facecolor=np.array(c) / 255, edgecolor="0.3", label=name)
               for name, c in COLOURS.items() if name in present]
    handles += [Line2D([], [], color=PATH_COLOUR, lw=1.6, label="path"),
                Line2D([], [], ls="", marker="o", mfc="black", mec="white", label="SP (order)"),
                Line2D([], [], ls="", marker="*", ms=12, mfc="gold", mec="black", label="start")]
    if show_candidates and len(cand):
        handles.append(Line2D([], [], ls="", marker=".", color="0.35", label="candidate"))
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 5),
               fontsize=8, frameon=False)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
    return fig
