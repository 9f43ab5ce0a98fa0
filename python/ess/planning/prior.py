"""The prior model of the PK phase (thesis §3.3.1): a 3D OctoMap or a 2D occupancy image.

`load_prior` accepts a world folder (its ``model.bt``; the start from its ``truth.npz``), a
``.bt``/``.ot`` file, or a ROS map_server YAML with its PGM/PNG image, and returns the projected
2D obstacle grid (not inflated). A 3D model is projected over ``floor_z + z_band``: real maps
rarely have their floor at z = 0, so the floor is detected unless given.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ess.errors import InputError
from ess.keys import KEY_OFFSET, centre, coord_to_key, corner
from ess.maps import OccupancyMap
from ess.planning.grid2d import FREE, OCCUPIED, UNKNOWN, Grid2D

log = logging.getLogger(__name__)

SLAB_GAP_M = 0.25  # occupied layers this close belong to one floor (a slab seen from both sides)
MAX_FLOOR_RUN_M = 0.5  # a column's lowest run thicker than this is a wall or a machine, no floor
YAML_KEYS = ("image", "resolution", "origin")


@dataclass
class Prior:
    kind: str  # "3d" or "2d"
    grid: Grid2D  # projected obstacle grid, not inflated
    occupancy: OccupancyMap | None  # the 3D model (None for a 2D prior)
    floor_z: float  # world z of the floor surface (0 for a 2D prior)
    start_xy: tuple[float, float] | None  # from the world folder or the caller
    resolution: float
    source: Path
    # A built world's hall box (from truth.npz): its floor, walls and roof lie outside.
    hall_bounds: tuple[np.ndarray, np.ndarray] | None = None


def _column_floor_tops(centres: np.ndarray, res: float) -> np.ndarray:
    """Per x-y column, the z key of the top voxel of its lowest run of occupied voxels.

    Layers up to SLAB_GAP_M apart join one run (a noisy floor two voxels thick, or a modelled
    slab whose inside is empty); runs thicker than MAX_FLOOR_RUN_M are walls and are dropped.
    """
    keys = coord_to_key(centres, res)
    col = (keys[:, 0] - keys[:, 0].min()) * (1 << 24) + (keys[:, 1] - keys[:, 1].min())
    order = np.lexsort((keys[:, 2], col))
    col, z = col[order], keys[order, 2]
    new_col = np.r_[True, col[1:] != col[:-1]]
    new_run = new_col | np.r_[True, np.diff(z) > int(SLAB_GAP_M / res + 1e-9) + 1]
    run = np.cumsum(new_run)
    lowest = run == run[new_col][np.cumsum(new_col) - 1]
    first = lowest & new_col
    last = lowest & np.r_[~lowest[1:] | new_col[1:], True]
    bottom, top = z[first], z[last]
    return top[(top - bottom + 1) * res <= MAX_FLOOR_RUN_M + 1e-9]


def detect_floor(occupancy: OccupancyMap) -> float:
    """World z of the floor surface: the dominant height where columns' lowest surfaces end.

    Returns the lower face of the floor's top voxel layer. A modelled floor surface on a voxel
    boundary is exactly there (OctoMap puts a boundary point in the voxel above); a scanned
    floor's noise spreads over two layers whose common face it is. Walls and objects standing
    on the floor end higher in their columns and do not form the mode.
    """
    return _detect_floor(occupancy.occupied_centers(), occupancy.resolution)


def _detect_floor(centres: np.ndarray, res: float) -> float:
    if centres.shape[0] == 0:
        raise InputError("the map has no occupied voxels, so no floor can be found")
    tops = _column_floor_tops(centres, res)
    if tops.size == 0:
        raise InputError("no floor found (no column has a thin lowest surface); "
                         "give the floor height (--floor-z)")
    values, counts = np.unique(tops, return_counts=True)
    floor_key = values[counts.argmax()]
    near = np.abs(tops - floor_key) <= round(0.3 / res)  # the floor, not what stands on it
    layers = tops[near] - KEY_OFFSET  # layer indices counted from z = 0, small numbers
    spread = (np.percentile(layers, 90) - np.percentile(layers, 10)) * res
    if spread > 0.1:  # more than the band's lower margin: a tilted or stepped floor
        log.warning("the floor is not level: its height varies by %.2f m (10-90 %%) around "
                    "z = %.2f; low obstacles may be missed or floor marked as obstacle",
                    spread, corner(floor_key, res))
    return float(corner(floor_key, res))


def _from_truth(folder: Path):
    """The layout's start (from truth.npz's OctoMap key; the layout is not in the folder)
    and the hall's box, or None for what the folder does not have."""
    path = folder / "truth.npz"
    if not path.is_file():
        return None, None
    try:
        with np.load(path) as z:  # only the members read here are decompressed
            key, res = np.asarray(z["start_key"], float), float(z["resolution"])
            hall = (z["hall_min"], z["hall_max"]) if "hall_min" in z.files else None
    except (OSError, KeyError, ValueError) as e:
        raise InputError(f"cannot read the start from truth.npz: {e}", path=path) from None
    x, y = centre(key[:2], res)
    return (float(x), float(y)), hall


def _load_3d(path: Path, floor_z, z_band, start, folder: Path | None) -> Prior:
    occupancy = OccupancyMap.read(path)
    centres = occupancy.occupied_centers()
    if centres.shape[0] == 0:
        raise InputError("the map has no occupied voxels (expected a model of the hall)",
                         path=path)
    res = occupancy.resolution
    if floor_z is None:
        try:
            floor_z = _detect_floor(centres, res)
        except InputError as e:
            raise InputError(str(e), path=path) from None
        log.info("%s: floor detected at z = %.3f m", path, floor_z)
    # The floor's own voxel layer (centre floor_z + res/2) must stay out of the band, also on
    # coarse maps where res/2 >= z_band[0].
    z_min = max(floor_z + z_band[0], floor_z + 0.5 * res + 1e-6 * res)
    grid = Grid2D.from_octree(occupancy, z_min, floor_z + z_band[1])
    if grid.count(FREE) == 0:
        # No free voxel in the band: a surface model of the twin, not a scan. As in §3.3.1,
        # a cell with no occupied voxel in the band is empty.
        grid = grid.with_unknown_as(FREE)
    hall = None
    if folder is not None:
        truth_start, hall = _from_truth(folder)
        start = start if start is not None else truth_start
    return Prior("3d", grid, occupancy, float(floor_z), start, res, folder or path, hall)


def _classify(image: np.ndarray, meta: dict, path: Path) -> np.ndarray:
    """map_server semantics: p = (255 - v) / 255 (v / 255 if negate); trinary thresholds."""
    mode = str(meta.get("mode", "trinary"))
    if mode not in ("trinary", "scale", "raw"):
        raise InputError(f"mode must be trinary, scale or raw, got {mode!r}", path=path,
                         field="mode")
    try:
        occ_t, free_t = (float(meta.get(k, d)) for k, d in
                         (("occupied_thresh", 0.65), ("free_thresh", 0.196)))
    except (TypeError, ValueError):
        raise InputError("thresholds must be numbers in [0, 1]", path=path,
                         field="occupied_thresh/free_thresh") from None
    if not 0 <= free_t <= occ_t <= 1:
        raise InputError(f"expected 0 <= free_thresh <= occupied_thresh <= 1, got {free_t}, "
                         f"{occ_t}", path=path, field="occupied_thresh/free_thresh")
    if mode == "raw":  # the pixel is the occupancy in percent; above 100 is unknown
        p = image / 100.0
        p[image > 100] = np.nan
    else:  # scale keeps only the thresholds here: our grid has no partial occupancy
        p = image / 255.0 if meta.get("negate", 0) else (255.0 - image) / 255.0
    out = np.full(image.shape, UNKNOWN, np.uint8)
    out[p > occ_t] = OCCUPIED
    out[p < free_t] = FREE
    return out


def _load_yaml(path: Path, start) -> Prior:
    try:
        meta = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise InputError(f"not a readable map YAML: {e}", path=path) from None
    if not isinstance(meta, dict):
        raise InputError("expected a map_server YAML mapping (image, resolution, origin)",
                         path=path)
    for key in YAML_KEYS:
        if key not in meta:
            raise InputError("missing key (a map_server YAML needs image, resolution, origin)",
                             path=path, field=key)
    try:
        res = float(meta["resolution"])
        origin = [float(v) for v in meta["origin"]]
    except (TypeError, ValueError):
        raise InputError("expected a number for resolution and [x, y, yaw] for origin",
                         path=path, field="resolution/origin") from None
    if not (math.isfinite(res) and res > 0):
        raise InputError(f"resolution must be > 0 m, got {res}", path=path, field="resolution")
    if len(origin) not in (2, 3):
        raise InputError(f"expected [x, y, yaw], got {origin}", path=path, field="origin")
    if len(origin) == 3 and abs(origin[2]) > 1e-9:
        raise InputError("rotated maps are not supported (yaw must be 0)", path=path,
                         field="origin")
    image_path = (path.parent / str(meta["image"])).resolve()
    try:
        from PIL import Image

        with Image.open(image_path) as img:
            arr = np.asarray(img.convert("RGB"), dtype=np.float64)
    except (OSError, ValueError) as e:
        raise InputError(f"cannot read the map image {image_path}: {e}", path=path,
                         field="image") from None
    gray = arr.mean(axis=2)  # map_server averages the colour channels
    cells = _classify(gray, meta, path)[::-1].copy()  # image row 0 is the top (max y)
    grid = Grid2D(cells, res, origin[:2])
    return Prior("2d", grid, None, 0.0, start, res, path)


def load_prior(path, floor_z: float | None = None, z_band: tuple[float, float] = (0.1, 0.9),
               start: tuple[float, float] | None = None) -> Prior:
    """Loads a world folder, a .bt/.ot octree or a map_server YAML as the PK phase's prior."""
    path = Path(path)
    if not path.exists():
        raise InputError("no such prior model (expected a world folder, .bt/.ot or map YAML)",
                         path=path)
    if not z_band[0] < z_band[1]:
        raise InputError(f"z band must be [low, high] with low < high, got {list(z_band)}",
                         field="z_band")
    if start is not None:
        start = (float(start[0]), float(start[1]))
    if path.is_dir():
        model = path / "model.bt"
        if not model.is_file():
            raise InputError("a world folder must hold model.bt (built by `ess world build`)",
                             path=path)
        return _load_3d(model, floor_z, z_band, start, path)
    suffix = path.suffix.lower()
    if suffix in (".bt", ".ot"):
        return _load_3d(path, floor_z, z_band, start, None)
    if suffix in (".yaml", ".yml"):
        return _load_yaml(path, start)
    raise InputError(f"unknown prior type {suffix!r} (expected a world folder, .bt, .ot, "
                     ".yaml)", path=path)
