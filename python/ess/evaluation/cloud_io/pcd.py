"""PCD (PCL and ROS tools) through pypcd4: ascii, binary and binary_compressed bodies."""

from __future__ import annotations

import logging
import struct
from pathlib import Path

import pydantic
import pypcd4

from ess.errors import InputError
from ess.evaluation.cloud_io.common import GatheredCloud, gather_table, unreadable

log = logging.getLogger(__name__)

_PCD_ERRORS = (pydantic.ValidationError, ValueError, RuntimeError, struct.error, OSError,
               KeyError, TypeError)


def read_pcd(path: Path, max_points: int | None) -> GatheredCloud:
    # pypcd4 reads the whole body at once (PCD files from PCL/ROS stay small enough)
    try:
        pcd = pypcd4.PointCloud.from_path(path)
    except _PCD_ERRORS as ex:
        raise unreadable("PCD", path, ex) from None
    body, meta = pcd.pc_data, pcd.metadata
    if len(body) != meta.points:
        raise InputError(f"holds {len(body)} of the {meta.points} points its header "
                         "announces (truncated?)", path=path)
    if tuple(meta.viewpoint) != (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0):
        log.warning("%s: VIEWPOINT %s is not applied; the points are taken as already in the "
                    "world frame", path, " ".join(map(str, meta.viewpoint)))
    return gather_table(path, body, body.dtype.names, max_points)
