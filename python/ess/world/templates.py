"""Templates: meshes centred in x-y (bounding-box centre at 0,0) with their bottom at z=0.

A template is either one of the procedural kinds shipped here (`template_names()`), named
`<kind>_<variant>` (manipulator_a, conveyor_b, fence_c ...), or a mesh file (OBJ/STL/PLY/DAE)
named by its path relative to the layout file; files are taken as they are, since the
importer writes them already centred (appendix A.3).
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

from ..errors import InputError
from . import templates_equipment, templates_robot, templates_structure

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".dae")

KINDS = ("manipulator", "car_body_holder", "type_tag_reader", "lifter", "filtration_station",
         "conveyor", "closet", "pedestal", "cable_channel", "fence")

_BUILDERS = {f"manipulator_{v}": functools.partial(templates_robot.build, v)
             for v in templates_robot.VARIANTS}
_BUILDERS.update(templates_equipment.BUILDERS)
_BUILDERS.update(templates_structure.BUILDERS)


def template_names() -> list[str]:
    """Names of the procedural templates, sorted."""
    return sorted(_BUILDERS)


def template_kind(template: str) -> str:
    """Kind of a template: its (file stem) name up to the last '_' (manipulator_b ->
    manipulator); the same rule as world.scene uses."""
    stem = template.replace("\\", "/").rsplit("/", 1)[-1].split(".", 1)[0]
    return stem.rsplit("_", 1)[0] if "_" in stem else stem


def is_mesh_path(template: str) -> bool:
    return template.lower().endswith(MESH_SUFFIXES)


@functools.cache
def _built(name: str) -> trimesh.Trimesh:
    return _BUILDERS[name]()


def make_template(name: str) -> trimesh.Trimesh:
    """A procedural template (deterministic; built once, a fresh copy every call)."""
    if name not in _BUILDERS:
        raise InputError(f"unknown template '{name}'; valid names: {', '.join(template_names())}"
                         " (or a mesh file path ending in .obj/.stl/.ply/.dae)", field="template")
    return _built(name).copy()


@functools.lru_cache(maxsize=256)
def _loaded(path: str, mtime_ns: int) -> trimesh.Trimesh:
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many types for bad files
        raise InputError(f"cannot read mesh: {exc}", path=path) from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError("mesh file holds no triangles", path=path)
    return mesh


def resolve_mesh_path(template: str, base_dir: str | os.PathLike | None) -> Path:
    path = Path(template)
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    return path


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except (OSError, ValueError):  # a name too long for the file system, a NUL byte
        return False


def load_template(name_or_path: str, base_dir: str | os.PathLike | None = None
                  ) -> trimesh.Trimesh:
    """A procedural template by name, or a mesh file by path relative to `base_dir`."""
    if name_or_path in _BUILDERS:
        return make_template(name_or_path)
    if is_mesh_path(name_or_path):
        path = resolve_mesh_path(name_or_path, base_dir)
        if not _is_file(path):
            raise InputError("template mesh file not found", path=path, field="template")
        return _loaded(str(path.resolve()), path.stat().st_mtime_ns).copy()
    return make_template(name_or_path)  # raises InputError listing the valid names


def template_exists(name_or_path: str, base_dir: str | os.PathLike | None = None) -> bool:
    """True for a procedural name or an existing mesh file (without loading it)."""
    if name_or_path in _BUILDERS:
        return True
    return is_mesh_path(name_or_path) and _is_file(resolve_mesh_path(name_or_path, base_dir))


def footprint(mesh: trimesh.Trimesh, matrix: np.ndarray | None = None) -> np.ndarray:
    """Convex hull (counter-clockwise, (K,2)) of the mesh's x-y projection after `matrix`."""
    v = np.asarray(mesh.vertices, float)
    if matrix is not None:
        m = np.asarray(matrix, float)
        v = v @ m[:3, :3].T + m[:3, 3]
    xy = v[:, :2]
    hull = ConvexHull(xy)
    return xy[hull.vertices]  # 2-D hulls come out counter-clockwise
