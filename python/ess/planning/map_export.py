"""A 2D grid as a ROS map_server map (YAML + PGM): for Nav2, and as a 2D prior for `ess plan`."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import yaml

from ess.fileio import atomic_path
from ess.planning.grid2d import FREE, OCCUPIED, Grid2D

# map_server's trinary reading: p = (255 - v) / 255; occupied > 0.65, free < 0.196.
PIXEL = {FREE: 254, OCCUPIED: 0}
UNKNOWN_PIXEL = 205


def save_map_server(grid: Grid2D, yaml_path: str | os.PathLike) -> Path:
    """Writes NAME.yaml and NAME.pgm; row 0 of the image is the map's top (max y)."""
    yaml_path = Path(yaml_path)
    image = np.full(grid.data.shape, UNKNOWN_PIXEL, np.uint8)
    for value, pixel in PIXEL.items():
        image[grid.data == value] = pixel
    image = image[::-1]  # map_server's first row is the top of the map
    pgm = yaml_path.with_suffix(".pgm")
    with atomic_path(pgm) as tmp:
        h, w = image.shape
        tmp.write_bytes(f"P5\n{w} {h}\n255\n".encode() + image.tobytes())
    meta = {"image": pgm.name, "resolution": float(grid.resolution),
            "origin": [float(grid.origin[0]), float(grid.origin[1]), 0.0], "negate": 0,
            "occupied_thresh": 0.65, "free_thresh": 0.196, "mode": "trinary"}
    with atomic_path(yaml_path) as tmp:
        tmp.write_text(yaml.safe_dump(meta, sort_keys=False))
    return yaml_path
