"""PLY (CloudCompare, ESS's tls.ply) through plyfile: any element with x, y, z, binary
bodies memory-mapped."""

from __future__ import annotations

import struct
from pathlib import Path

import plyfile

from ess.errors import InputError
from ess.evaluation.cloud_io.common import GatheredCloud, gather_table, unreadable

_PLY_ERRORS = (plyfile.PlyParseError, ValueError, OSError, struct.error, KeyError, IndexError)


def read_ply(path: Path, max_points: int | None) -> GatheredCloud:
    try:  # binary bodies are memory-mapped: pages are read as the chunks touch them
        ply = plyfile.PlyData.read(str(path))
        elements = list(ply.elements)
        element = next((e for e in elements if e.name == "vertex" and _has_xyz(e)),
                       next((e for e in elements if _has_xyz(e)), None))
        if element is None:
            found = "; ".join(f"{e.name}({', '.join(p.name for p in e.properties)})"
                              for e in elements) or "no elements"
            raise InputError(f"no element with scalar properties x, y, z (found {found})",
                             path=path)
        return gather_table(path, element.data, [p.name for p in element.properties],
                             max_points)
    except _PLY_ERRORS as ex:
        raise unreadable("PLY", path, ex) from None


def _has_xyz(element: plyfile.PlyElement) -> bool:
    scalar = {p.name for p in element.properties if not isinstance(p, plyfile.PlyListProperty)}
    return scalar.issuperset("xyz")
