"""Gathered point-cloud density (§3.6.2, Figs. 3.10 / 4.2 / 4.17): for every reference point
the distance to the nearest gathered point.

Zero means the surface there was gathered; a larger distance means it was missed (the nearest
gathered point lies elsewhere) or measured elsewhere (noise, a moved object — which is why the
thesis computes density against the test model, the truth, not the twin). The reference holds
the hall's shell too (floor, walls, roof: ids < 0); the per-object figures and the heat map use
the objects only, the percentiles are given for both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ess.evaluation.registration import nearest_distances
from ess.fileio import atomic_path

PERCENTILES = (50, 75, 90, 95, 99)
HISTOGRAM_BINS = 40


@dataclass(frozen=True)
class Density:
    distances: np.ndarray  # (N,) float32, one per reference point (inf: nothing gathered
    #   within the search radius, evaluation.density_max_m)
    ids: np.ndarray  # (N,) int32 object id of each reference point (< 0: the shell)

    def percentiles(self, objects_only: bool = False) -> dict:
        d = self.distances[self.ids >= 0] if objects_only else self.distances
        if not len(d):
            return {}
        # No interpolation: a percentile among the "not gathered" (inf) is inf, not NaN.
        return {f"p{p}": float(np.percentile(d, p, method="inverted_cdf"))
                for p in PERCENTILES} | {"points": int(len(d)),
                                         "within_max": float(np.mean(np.isfinite(d)))}

    def histogram(self, max_m: float, objects_only: bool = True) -> dict:
        """Counts in HISTOGRAM_BINS bins over [0, max_m], plus those farther (or nothing)."""
        d = self.distances[self.ids >= 0] if objects_only else self.distances
        counts, edges = np.histogram(d[d <= max_m], bins=HISTOGRAM_BINS, range=(0.0, max_m))
        return {"edges_m": [float(e) for e in edges], "counts": [int(c) for c in counts],
                "beyond": int(np.sum(~(d <= max_m)))}

    def per_object(self, count: int, within: tuple[float, ...]) -> np.ndarray:
        """(count, len(within)) share of each object's reference points within each distance
        (NaN for an object without reference points)."""
        ok = self.ids >= 0
        ids, d = self.ids[ok], self.distances[ok]
        total = np.bincount(ids, minlength=count)[:count].astype(np.float64)
        out = np.full((count, len(within)), math.nan)
        for j, w in enumerate(within):
            near = np.bincount(ids[d <= w], minlength=count)[:count]
            with np.errstate(invalid="ignore", divide="ignore"):
                out[:, j] = np.where(total > 0, near / total, math.nan)
        return out


def density(reference: np.ndarray, ids: np.ndarray, gathered: np.ndarray, max_m: float,
            threads: int = 0) -> Density:
    """Nearest-gathered-point distance of every reference point (PCL kd-tree in the core);
    +inf where none is within max_m (evaluation.density_max_m: farther is "not gathered")."""
    return Density(nearest_distances(reference, gathered, threads=threads, max_distance=max_m),
                   np.asarray(ids, np.int32))


def cumulative_density(reference: np.ndarray, ids: np.ndarray, groups: list[np.ndarray],
                       max_m: float, threads: int = 0) -> list[Density]:
    """Density after each group of gathered points is added (groups[0], groups[0..1], ...).

    The distance to a union is the minimum of the distances to its parts, so each group's
    tree is built once and a 40-scan mission scored after 25, 30, 35 and 40 scans costs one
    tree over all points, not four."""
    out, best = [], None
    for g in groups:
        d = nearest_distances(reference, g, threads=threads, max_distance=max_m)
        best = d if best is None else np.minimum(best, d)
        out.append(Density(best, np.asarray(ids, np.int32)))
    return out


def plot_density(points: np.ndarray, dens: Density, path_png, cell_m: float, max_m: float,
                 title: str = "") -> None:
    """Top-view heat map of the objects' distances (median per cell, Fig. 4.17: blue = gathered,
    red = missed) with the histogram of distances beside the colour scale."""
    from matplotlib import colormaps
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    ok = dens.ids >= 0
    xy, d = np.asarray(points)[ok, :2].astype(np.float64), dens.distances[ok]
    fig = Figure(figsize=(11.0, 6.0), dpi=100, layout="constrained")
    grid = fig.add_gridspec(1, 2, width_ratios=[5, 1])
    ax, hist = fig.add_subplot(grid[0]), fig.add_subplot(grid[1])
    cmap, norm = colormaps["jet"], Normalize(0.0, max_m)
    if len(xy):
        lo = np.floor(xy.min(axis=0) / cell_m) * cell_m
        cells = np.floor((xy - lo) / cell_m).astype(np.int64)
        dims = cells.max(axis=0) + 1
        flat = cells[:, 1] * dims[0] + cells[:, 0]
        order = np.lexsort((np.minimum(d, max_m), flat))  # by cell, then by distance
        flat_sorted = flat[order]
        starts = np.flatnonzero(np.r_[True, flat_sorted[1:] != flat_sorted[:-1]])
        ends = np.r_[starts[1:], len(flat_sorted)]
        median = np.minimum(d, max_m)[order][(starts + ends - 1) // 2]  # lower median
        image = np.full(int(dims[0] * dims[1]), np.nan)
        image[flat_sorted[starts]] = median
        extent = (lo[0], lo[0] + dims[0] * cell_m, lo[1], lo[1] + dims[1] * cell_m)
        im = ax.imshow(image.reshape(dims[1], dims[0]), origin="lower", extent=extent,
                       cmap=cmap, norm=norm, interpolation="nearest")
        fig.colorbar(im, ax=ax, label="distance to the nearest gathered point [m]",
                     shrink=0.8)
        clipped = np.minimum(d[~np.isnan(d)], max_m)  # not gathered (inf): the top bin
        counts, edges = np.histogram(clipped, bins=HISTOGRAM_BINS, range=(0.0, max_m))
        centres = (edges[:-1] + edges[1:]) / 2
        hist.barh(centres, counts, height=edges[1] - edges[0],
                  color=cmap(norm(centres)), edgecolor="none")
        hist.set_ylim(0.0, max_m)
        hist.set_xscale("log")  # the gathered surfaces pile up in the first bins
    ax.set_aspect("equal")
    ax.set_xlabel("X position [m]")
    ax.set_ylabel("Y position [m]")
    ax.set_title(title or "Gathered point cloud density", fontsize="medium")
    hist.set_xlabel("reference points")
    hist.set_ylabel(f"distance [m] (≥ {max_m:g} m: in the top bin)")
    with atomic_path(path_png) as tmp:
        fig.savefig(tmp, format="png")
