"""Scanning position candidates (SPCs, thesis §3.3.1) on the inflated 2D grid.

The grid is subsampled uniformly with a step (a lattice with a random phase), each sample is
disturbed by a random offset in both coordinates and kept if the disturbed cell is free and
reachable from the start; otherwise it is disturbed again, up to `max_redraws` times, then
dropped. All randomness comes from the caller's generator, so a seed fixes the candidates.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass

import numpy as np
from scipy import ndimage

from ess.errors import InputError
from ess.planning.grid2d import FREE, UNKNOWN, Grid2D

log = logging.getLogger(__name__)

LARGE_REGION_FRACTION = 0.1  # a suggested start lies in a region ≥ 10 % of the largest one
_EIGHT = np.ones((3, 3), bool)  # Grid2D.reachable is 8-connected (diagonal steps allowed)


@dataclass
class CandidateReport:
    lattice: int  # lattice points tried
    kept: int  # unique candidate cells returned
    dropped: int  # lattice points with no valid draw after all redraws
    redrawn: int  # kept lattice points that needed more than one draw
    duplicates: int  # kept draws landing on a cell another one already took

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


def _fmt(xy) -> str:
    return f"({xy[0]:.2f}, {xy[1]:.2f})"


def _nearest_open_cell(inflated: Grid2D, xy: tuple[float, float]) -> tuple[float, float] | None:
    """World centre of the free cell nearest to xy inside a large connected free region."""
    labels, n = ndimage.label(inflated.data == FREE, structure=_EIGHT)
    if n == 0:
        return None
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    large = sizes >= LARGE_REGION_FRACTION * sizes.max()
    ys, xs = np.nonzero(large[labels])
    cells = np.stack([xs, ys], axis=1)
    centres = inflated.cell_to_world(cells)
    best = np.argmin(((centres - np.asarray(xy)) ** 2).sum(axis=1))
    return float(centres[best, 0]), float(centres[best, 1])


def _hint(inflated: Grid2D, xy) -> str:
    near = _nearest_open_cell(inflated, xy)
    return ("nearest free reachable cell: " + _fmt(near)) if near else "the map has no free cell"


def resolve_start(inflated: Grid2D, start_xy: tuple[float, float], source=None,
                  inflation_m: float | None = None) -> tuple[int, int]:
    """The start's cell; InputError if it is outside the map, in an obstacle or unknown."""
    x, y = float(start_xy[0]), float(start_xy[1])
    ox, oy = inflated.origin
    res = inflated.resolution
    cx, cy = (int(v) for v in inflated.world_to_cell(np.array([[x, y]]))[0])
    if not (0 <= cx < inflated.width and 0 <= cy < inflated.height):
        raise InputError(
            f"start {_fmt((x, y))} is outside the map [{ox:.2f}, {ox + inflated.width * res:.2f}]"
            f" × [{oy:.2f}, {oy + inflated.height * res:.2f}]", path=source, field="start")
    value = int(inflated.data[cy, cx])
    if value != FREE:
        if value == UNKNOWN:
            where = "in unknown space"
        elif inflation_m:
            where = f"inside an obstacle (inflated by {inflation_m:.2f} m)"
        else:
            where = "inside an obstacle"
        raise InputError(f"start {_fmt((x, y))} is {where}; {_hint(inflated, (x, y))}",
                         path=source, field="start")
    return cx, cy


def reachable_mask(inflated: Grid2D, start_cell: tuple[int, int], source=None) -> np.ndarray:
    """(height, width) bool of free cells reachable from the start; InputError if that is
    nothing but the start cell itself (an enclosed pocket)."""
    mask = inflated.reachable(start_cell)
    n = int(mask.sum())
    xy = inflated.cell_to_world(np.asarray([start_cell]))[0]
    if n <= 1:
        raise InputError(f"nothing is reachable from the start {_fmt(xy)} (it is enclosed by "
                         f"obstacles); {_hint(inflated, xy)}", path=source, field="start")
    free = int((inflated.data == FREE).sum())
    if n < LARGE_REGION_FRACTION * free:  # planning proceeds, but the user should know
        log.warning("only %.1f m² of %.1f m² free space is reachable from the start %s; %s",
                    n * inflated.resolution ** 2, free * inflated.resolution ** 2, _fmt(xy),
                    _hint(inflated, xy))
    return mask


def sample_candidates_with_report(
        inflated: Grid2D, reachable: np.ndarray, step_m: float, rng: np.random.Generator,
        offset_m: float | None = None, max_redraws: int = 5,
) -> tuple[np.ndarray, CandidateReport]:
    """§3.3.1 SPCs as unique (N, 2) int32 cells (x, y), sorted, and what happened to them."""
    res = inflated.resolution
    if not step_m > 0:
        raise InputError(f"candidate step must be > 0 m, got {step_m}", field="step")
    offset_m = step_m / 2 if offset_m is None else float(offset_m)
    if not offset_m >= 0:
        raise InputError(f"candidate offset must be >= 0 m, got {offset_m}", field="offset")
    if max_redraws < 0:
        raise InputError(f"max_redraws must be >= 0, got {max_redraws}", field="max_redraws")
    reachable = np.asarray(reachable, bool)
    if reachable.shape != inflated.shape:
        raise ValueError(f"reachable: expected shape {inflated.shape}, got {reachable.shape}")
    valid = reachable & (inflated.data == FREE)

    # Lattice in continuous cell coordinates with one random phase per axis.
    step, off = step_m / res, offset_m / res
    phase = rng.uniform(0.0, step, size=2)
    gx = np.arange(phase[0], inflated.width, step)
    gy = np.arange(phase[1], inflated.height, step)
    lattice = np.stack(np.meshgrid(gx, gy, indexing="xy"), axis=-1).reshape(-1, 2)
    n = len(lattice)
    # All draws up front: the outcome of one point never shifts the random stream of another.
    draws = lattice[None] + rng.uniform(-off, off, size=(max_redraws + 1, n, 2))
    cells = np.floor(draws).astype(np.int64)
    inside = ((cells[..., 0] >= 0) & (cells[..., 0] < inflated.width)
              & (cells[..., 1] >= 0) & (cells[..., 1] < inflated.height))
    ok = np.zeros(inside.shape, bool)
    ok[inside] = valid[cells[..., 1][inside], cells[..., 0][inside]]
    kept = ok.any(axis=0)
    first = ok.argmax(axis=0)  # the first valid draw of each point
    chosen = cells[first[kept], np.nonzero(kept)[0]]
    unique = np.unique(chosen, axis=0).astype(np.int32) if len(chosen) else \
        np.zeros((0, 2), np.int32)
    report = CandidateReport(lattice=n, kept=len(unique), dropped=int(n - kept.sum()),
                             redrawn=int((first[kept] > 0).sum()),
                             duplicates=int(len(chosen) - len(unique)))
    return np.ascontiguousarray(unique), report


def sample_candidates(inflated: Grid2D, reachable: np.ndarray, step_m: float,
                      rng: np.random.Generator, offset_m: float | None = None,
                      max_redraws: int = 5) -> np.ndarray:
    """§3.3.1 SPCs as unique (N, 2) int32 cells (x, y); see sample_candidates_with_report."""
    return sample_candidates_with_report(inflated, reachable, step_m, rng, offset_m,
                                         max_redraws)[0]
