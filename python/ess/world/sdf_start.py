"""A free robot start for an imported world.

Bounding-box footprints do not work here: the ground and the walls each cover the whole
hall. So the start is chosen on a 2D grid of what the objects' surfaces occupy in the
planner's height band (z 0.1–0.9 m, where the 2D prior is projected), inflated by the
robot's half length, and restricted to the largest connected free region (the hall floor,
not the inside of a closed box). The world origin is used when it is such a cell (worlds
are usually authored around it); otherwise the such cell nearest to the hall centre.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numpy as np
import trimesh
from scipy import ndimage

log = logging.getLogger(__name__)

BAND = (0.1, 0.9)  # m: the 2D projection band of the PK planner (DESIGN: planning)
ROBOT_RADIUS = 0.5  # m: half the Husky's ~1.0 m length
_MAX_SAMPLES = 4_000_000  # per mesh; keeps huge, finely gridded worlds in memory
_MAX_CELLS = 4_000_000  # of the start search grid (a 200 x 200 m hall at 0.1 m)


def _band_points(mesh: trimesh.Trimesh, spacing: float, rng: np.random.Generator) -> np.ndarray:
    """Points on the mesh surface inside the height band, about `spacing` apart or closer."""
    z = mesh.vertices[mesh.faces][:, :, 2]
    faces = np.nonzero((z.max(axis=1) >= BAND[0]) & (z.min(axis=1) <= BAND[1]))[0]
    if not len(faces):
        return np.zeros((0, 3))
    part = mesh.submesh([faces], append=True)
    count = int(min(_MAX_SAMPLES, part.area / spacing**2 + 1))
    points, _ = trimesh.sample.sample_surface(part, count, seed=rng)
    points = np.vstack([points, part.vertices])
    return points[(points[:, 2] >= BAND[0]) & (points[:, 2] <= BAND[1])]


def free_start(meshes: Sequence[trimesh.Trimesh], lo: np.ndarray, hi: np.ndarray,
               resolution: float, seed: int = 0) -> tuple[float, float]:
    """(x, y) of a free start cell centre in the world frame; see the module docstring."""
    rng = np.random.default_rng(seed)
    cells = np.prod(np.maximum(np.ceil((hi - lo) / resolution), 1))
    if cells > _MAX_CELLS:  # a huge world: search on coarser cells, in bounded memory
        resolution *= math.ceil(math.sqrt(cells / _MAX_CELLS))
    shape = np.maximum(np.ceil((hi - lo) / resolution).astype(int), 1)
    occupied = np.zeros(shape, bool)
    for mesh in meshes:
        pts = _band_points(mesh, resolution / 3, rng)
        ij = np.floor((pts[:, :2] - lo) / resolution).astype(int)
        ij = ij[np.all((ij >= 0) & (ij < shape), axis=1)]
        occupied[ij[:, 0], ij[:, 1]] = True
    r = int(np.ceil(ROBOT_RADIUS / resolution))
    disk = np.hypot(*np.mgrid[-r : r + 1, -r : r + 1]) <= r
    free = ~ndimage.binary_dilation(occupied, disk)
    labels, count = ndimage.label(free)
    centres = lo + (np.indices(shape).reshape(2, -1).T + 0.5) * resolution
    centre = (lo + hi) / 2
    if count == 0:
        log.warning("no free cell for the robot start; using the hall centre")
        return float(centre[0]), float(centre[1])
    largest = 1 + int(np.argmax(ndimage.sum_labels(free, labels, range(1, count + 1))))
    ok = labels.reshape(-1) == largest
    origin_cell = tuple(np.floor(-lo / resolution).astype(int))
    if np.all(lo < 0) and np.all(hi > 0) and labels[origin_cell] == largest:
        return 0.0, 0.0  # the origin is inside the hall and free: start exactly there
    best = np.argmin(np.where(ok, np.linalg.norm(centres - centre, axis=1), np.inf))
    return float(centres[best, 0]), float(centres[best, 1])
