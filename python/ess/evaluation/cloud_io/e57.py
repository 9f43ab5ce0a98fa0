"""E57 (a scanner's own export: Leica Cyclone, FARO Scene, Trimble RealWorks) through pye57:
every scan moved by its own pose into the file's frame."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pye57
from pye57 import libe57
from scipy.spatial.transform import Rotation

from ess.errors import InputError
from ess.evaluation.cloud_io import common
from ess.evaluation.cloud_io.common import Gather, GatheredCloud, Thinning, unreadable

_CARTESIAN = ("cartesianX", "cartesianY", "cartesianZ")
_SPHERICAL = ("sphericalRange", "sphericalAzimuth", "sphericalElevation")


def read_e57(path: Path, max_points: int | None) -> GatheredCloud:
    try:
        with pye57.E57(str(path)) as e57:
            headers = [e57.get_header(i) for i in range(e57.scan_count)]
            total = sum(h.point_count for h in headers)
            thin = Thinning(total, max_points)
            gather = Gather(path, thin.want, scan=True, object_id=False)
            for index, header in enumerate(headers):
                _read_e57_scan(e57, header, index, path, thin, gather)
    except libe57.E57Exception as ex:
        raise unreadable("E57", path, ex) from None
    return gather.finish()


def _e57_pose(header: pye57.ScanHeader, index: int,
              path: Path) -> Callable[[np.ndarray], None] | None:
    """The scan's pose as an in-place transform of a block, None if it has none (identity)."""
    node = header.node
    if not node.isDefined("pose"):
        return None
    pose = node["pose"]

    def value(group: str, key: str, default: float) -> float:
        # by name, not by child order: the standard does not fix the order of w,x,y,z
        return (float(pose[group][key].value()) if pose.isDefined(f"{group}/{key}")
                else default)

    w, x, y, z = (value("rotation", k, d) for k, d in (("w", 1.0), ("x", 0.0), ("y", 0.0),
                                                       ("z", 0.0)))
    try:  # scipy wants scalar-last and normalises
        rot = Rotation.from_quat([x, y, z, w]).as_matrix()
    except ValueError:
        raise InputError(f"scan {index} has a zero rotation quaternion", path=path) from None
    t = np.array([value("translation", k, 0.0) for k in "xyz"])

    def transform(block: np.ndarray) -> None:
        # local -> file frame, p' = R p + t, column by column: a (m,3) @ (3,3) matmul goes
        # through BLAS threads and was ten times slower on a busy machine
        x, y, z = (block[:, i].copy() for i in range(3))
        for i in range(3):
            block[:, i] = rot[i, 0] * x + rot[i, 1] * y + rot[i, 2] * z + t[i]

    return transform


def _read_e57_scan(e57: pye57.E57, header: pye57.ScanHeader, index: int, path: Path,
                   thin: Thinning, gather: Gather) -> None:
    fields = set(header.point_fields)
    if fields.issuperset(_CARTESIAN):
        coords, state = _CARTESIAN, "cartesianInvalidState"
    elif fields.issuperset(_SPHERICAL):
        coords, state = _SPHERICAL, "sphericalInvalidState"
    else:
        raise InputError(f"scan {index} has neither {'/'.join(_CARTESIAN)} nor "
                         f"{'/'.join(_SPHERICAL)} (it has {', '.join(sorted(fields))})",
                         path=path)
    names = list(coords) + ([state] if state in fields else [])
    count = header.point_count
    if count == 0:
        return
    transform = _e57_pose(header, index, path)
    data, buffers = e57.make_buffers(names, min(common.CHUNK, count))
    reader = header.points.reader(buffers)
    done = 0
    try:
        while (k := reader.read()) > 0:
            keep = thin.pick(k)
            if state in data:  # 0 valid; 1 direction only, 2 no return: no position to use
                valid = data[state][:k] == 0
                keep = valid if keep is None else keep[valid[keep]]
            cols = [data[c][:k] for c in coords]
            if coords is _SPHERICAL:  # the E57 standard's convention, angles in radians
                cols = [cols[i][keep] for i in range(3)] if keep is not None else cols
                keep = None
                r, az, el = cols
                r_cos = r * np.cos(el)
                cols = [r_cos * np.cos(az), r_cos * np.sin(az), r * np.sin(el)]
            gather.add(cols, keep, scan=index, transform=transform)
            done += k
    finally:
        reader.close()
    if done != count:
        raise InputError(f"scan {index} holds {done} of the {count} points its header "
                         "announces (truncated?)", path=path)
