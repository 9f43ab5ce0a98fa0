"""Visual geometry of SDF models as triangle meshes in metres, in the model's frame.

Collada: trimesh (pycollada) applies the `<node>` matrices of the visual scene but neither
`<unit meter>` (it only records it in metadata) nor `<up_axis>`. Gazebo (classic and
gz-common) applies the unit and ignores up_axis (gazebo-classic issue #1305), so by default
we do the same, which is what puts an object where Gazebo shows it. `honour_up_axis=True`
rotates Y_UP/X_UP files to z-up as the COLLADA spec asks, for meshes authored that way.
"""

from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import trimesh

from ess.errors import InputError
from ess.world.sdf_model import ModelLibrary, include_pose, scale_of
from ess.world.sdf_pose import model_frames, pose_matrix, pose_of

log = logging.getLogger(__name__)
# Rx(+90°) takes +y to +z; Ry(-90°) takes +x to +z.
_UP_TO_Z = {"Y_UP": pose_matrix(0, 0, 0, math.pi / 2, 0, 0),
            "X_UP": pose_matrix(0, 0, 0, 0, -math.pi / 2, 0)}


def collada_asset(path: Path) -> tuple[float, str]:
    """(`<unit meter>`, `<up_axis>`) of a Collada file; COLLADA's defaults are 1.0, Y_UP."""
    meter, up = 1.0, "Y_UP"
    try:
        for _, el in ET.iterparse(path):
            tag = el.tag.rsplit("}", 1)[-1]
            if tag == "unit" and el.get("meter"):
                meter = float(el.get("meter"))
            elif tag == "up_axis" and el.text:
                up = el.text.strip().upper()
            elif tag == "asset":
                break  # the asset block comes first; no need to read the geometry here
    except (ET.ParseError, ValueError) as err:
        raise InputError(f"not a readable Collada file ({err})", path) from None
    return meter, up


def _bare(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    # Geometry only: materials/textures of different visuals cannot always be merged.
    return trimesh.Trimesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces), process=False)


def _plane(normal: np.ndarray, size: np.ndarray) -> trimesh.Trimesh:
    sx, sy = size / 2
    quad = trimesh.Trimesh([[-sx, -sy, 0], [sx, -sy, 0], [sx, sy, 0], [-sx, sy, 0]],
                           [[0, 1, 2], [0, 2, 3]], process=False)
    quad.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], normal))
    return quad


class GeometryBuilder:
    """Builds (and caches) meshes of geometry elements and whole models."""

    def __init__(self, library: ModelLibrary, honour_up_axis: bool = False):
        self.library, self.honour_up_axis = library, honour_up_axis
        self._files: dict[Path, trimesh.Trimesh] = {}

    def mesh_file(self, path: Path) -> trimesh.Trimesh:
        """A mesh file in metres with Gazebo's axes; a copy the caller may transform."""
        if path not in self._files:
            try:
                mesh = _bare(trimesh.load(path, force="scene").to_mesh())
            except InputError:
                raise
            except Exception as err:  # trimesh raises many kinds for unreadable files
                raise InputError(f"cannot read mesh ({type(err).__name__}: {err})", path) from None
            if path.suffix.lower() == ".dae":
                meter, up = collada_asset(path)
                mesh.apply_scale(meter)
                if self.honour_up_axis and up in _UP_TO_Z:
                    mesh.apply_transform(_UP_TO_Z[up])
            if len(mesh.faces) == 0:
                raise InputError("mesh has no triangles", path)
            self._files[path] = mesh
        return self._files[path].copy()

    def geometry(self, geom: ET.Element, sdf_path: Path, where: str) -> trimesh.Trimesh | None:
        """The mesh of a `<geometry>` element in its visual's frame; None if not renderable."""
        shape = next(iter(geom), None)
        kind = shape.tag if shape is not None else "nothing"

        def num(tag: str, default: str, positive: bool = True) -> np.ndarray:
            text = (shape.findtext(tag) or "").strip() or default
            try:
                vals = np.array([float(v) for v in text.split()])
            except ValueError:
                vals = np.array([])
            if len(vals) != len(default.split()) or not np.all(np.isfinite(vals)) or (
                    positive and np.any(vals <= 0)):
                want = f"{len(default.split())} {'positive ' * positive}numbers"
                raise InputError(f"{where}: <{kind}><{tag}> '{text}': expected {want}", sdf_path)
            return vals

        if kind == "mesh":
            uri = (shape.findtext("uri") or "").strip()
            if not uri:
                raise InputError(f"{where}: <mesh> without <uri>; expected a mesh file", sdf_path)
            mesh = self.mesh_file(self.library.resolve(uri, sdf_path, f"{where} <mesh> <uri>"))
            if shape.find("submesh") is not None:
                log.warning("%s: %s <submesh> ignored, the whole mesh is used", sdf_path, where)
            scale = scale_of(shape.find("scale"), sdf_path, f"{where} <scale>")
            return mesh.apply_transform(np.diag([*scale, 1.0]))
        if kind == "box":
            return trimesh.creation.box(extents=num("size", "1 1 1"))
        if kind == "cylinder":
            return trimesh.creation.cylinder(radius=num("radius", "1")[0],
                                             height=num("length", "1")[0])
        if kind == "sphere":
            return trimesh.creation.uv_sphere(radius=num("radius", "1")[0])
        if kind == "capsule":
            return trimesh.creation.capsule(height=num("length", "1")[0],
                                            radius=num("radius", "0.5")[0])
        if kind == "ellipsoid":
            return trimesh.creation.uv_sphere(1.0).apply_scale(num("radii", "1 1 1"))
        if kind == "plane":
            normal = num("normal", "0 0 1", positive=False)
            if not np.linalg.norm(normal) > 0:
                raise InputError(f"{where}: <plane><normal> is 0 0 0; expected a direction",
                                 sdf_path)
            return _plane(normal, num("size", "1 1"))
        log.warning("%s: %s has <%s> geometry, which is not imported", sdf_path, where, kind)
        return None

    def model(self, model: ET.Element, sdf_path: Path, with_includes: bool = True,
              depth: int = 0) -> trimesh.Trimesh | None:
        """All visuals of a model (its links, nested models and, unless told otherwise,
        includes) merged in the model's frame; None when it has nothing to render."""
        frames = model_frames(model, sdf_path)
        name = model.get("name", "")
        parts = []
        for link in model.findall("link"):
            for vis in link.findall("visual"):
                where = f"model '{name}' link '{link.get('name')}' visual '{vis.get('name')}'"
                geom = vis.find("geometry")
                mesh = self.geometry(geom, sdf_path, where) if geom is not None else None
                if mesh is not None:
                    mesh.apply_transform(frames.place(*pose_of(vis, sdf_path), link.get("name")))
                    parts.append(mesh)
        for nested in model.findall("model"):
            mesh = self.model(nested, sdf_path, with_includes, depth + 1)
            if mesh is not None:
                parts.append(mesh.apply_transform(frames.resolve(nested.get("name", ""))))
        for inc in model.findall("include") if with_includes else []:
            inner, inner_path, _ = self.library.include(inc, sdf_path, depth + 1)
            mesh = self.model(inner, inner_path, True, depth + 1)
            if mesh is not None:
                where = include_pose(inc, inner, sdf_path, inner_path)
                parts.append(mesh.apply_transform(frames.place(*where)))
        if not parts:
            return None
        return trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]
