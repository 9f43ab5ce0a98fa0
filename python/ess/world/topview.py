"""Top view of a built world: footprints coloured by kind, names of the big ones, the start.

Uses matplotlib's object API with the Agg canvas (no pyplot), so it works headless and does
not touch global figure state of a caller.
"""

from __future__ import annotations

import os
from collections import Counter

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon, Rectangle
from scipy.spatial import ConvexHull, QhullError

from ess.fileio import atomic_path
from ess.world.scene import Scene

BIG_FOOTPRINT = 4.0  # m²: objects at least this big get their name written on them


def footprint(vertices: np.ndarray) -> np.ndarray:
    """Convex hull of the x-y projection, (K,2) counter-clockwise."""
    xy = np.unique(np.round(vertices[:, :2], 6), axis=0)
    try:
        return xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):  # degenerate (flat or tiny): its bounding box instead
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        return np.array([lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]])


def _area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1))))


def plot_topview(scene: Scene, layout, path: str | os.PathLike, title: str | None = None,
                 dpi: int = 120) -> None:
    """Writes a PNG top view of the scene atomically."""
    lo = np.asarray(layout.origin, float)
    size = np.asarray(layout.hall_size, float)
    aspect = size[1] / max(size[0], 1e-9)
    fig = Figure(figsize=(12, max(4.0, min(12.0, 12 * aspect + 1.5))), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)

    kinds = sorted({o.kind for o in scene.objects})
    cmap = matplotlib.colormaps["tab10" if len(kinds) <= 10 else "tab20"]
    colour = {k: cmap(i % cmap.N) for i, k in enumerate(kinds)}
    counts = Counter(o.kind for o in scene.objects)
    # Tall objects last, so that they are drawn over low ones (cable channels under robots).
    for obj in sorted(scene.objects, key=lambda o: float(o.vertices[:, 2].max())):
        poly = footprint(obj.vertices)
        ax.add_patch(Polygon(poly, closed=True, facecolor=colour[obj.kind], edgecolor="k",
                             linewidth=0.4, alpha=0.85))
        if _area(poly) >= BIG_FOOTPRINT:
            c = poly.mean(axis=0)
            ax.text(c[0], c[1], obj.name, fontsize=5, ha="center", va="center", clip_on=True)
    for k in kinds:
        ax.add_patch(Rectangle((0, 0), 0, 0, facecolor=colour[k], edgecolor="k",
                               label=f"{k} ({counts[k]})"))

    ax.add_patch(Rectangle(lo[:2], size[0], size[1], fill=False, edgecolor="k", linewidth=1.5,
                           label="hall"))
    sx, sy = layout.start
    ax.plot([sx], [sy], marker="*", markersize=14, color="red", markeredgecolor="k",
            linestyle="none", label="start")
    margin = 0.03 * max(size[0], size[1])
    ax.set_xlim(lo[0] - margin, lo[0] + size[0] + margin)
    ax.set_ylim(lo[1] - margin, lo[1] + size[1] + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, linewidth=0.3, alpha=0.5)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    head = f"{title}: " if title else ""
    ax.set_title(f"{head}{len(scene.objects)} objects of {len(kinds)} kinds, hall "
                 f"{size[0]:g} × {size[1]:g} × {size[2]:g} m")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", bbox_inches="tight")
