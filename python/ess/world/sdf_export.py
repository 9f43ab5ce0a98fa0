"""Gazebo export: world.sdf (SDF 1.7) + meshes/<template>.obj in the world folder.

One static model per object (a link with a visual and a collision that use the template's
mesh) posed by its layout row, one static model "shell" with a box per shell part, a ground
plane below the shell and a sun. Mesh URIs are relative to the SDF file ("meshes/x.obj"),
which Gazebo (gz-sim / Ignition) resolves against the world file's folder, so the folder can
be moved or renamed (the build writes it under a temporary name first).
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import trimesh

from ess.fileio import atomic_path
from ess.world.scene import Scene

SDF_VERSION = "1.7"


def mesh_file_names(templates) -> dict[str, str]:
    """Template name (or path) -> a unique, file-safe stem for meshes/<stem>.obj."""
    out: dict[str, str] = {}
    used: set[str] = set()
    for name in templates:
        stem = re.sub(r"[^A-Za-z0-9_.-]", "_", Path(str(name)).stem) or "template"
        cand, n = stem, 1
        while cand in used:
            n += 1
            cand = f"{stem}_{n}"
        used.add(cand)
        out[name] = cand
    return out


def _pose(x, y, z, roll=0.0, pitch=0.0, yaw=0.0) -> str:
    return " ".join(f"{v:.9g}" for v in (x, y, z, roll, pitch, yaw))


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrib) -> ET.Element:
    e = ET.SubElement(parent, tag, attrib)
    if text is not None:
        e.text = text
    return e


def _geometry_link(model: ET.Element, name: str, fill) -> None:
    link = _sub(model, "link", name=name)
    for kind in ("visual", "collision"):
        fill(_sub(_sub(link, kind, name=f"{name}_{kind}"), "geometry"))


def write_obj(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Minimal OBJ (v/f lines) written atomically; fast enough for millions of faces."""
    with atomic_path(path) as tmp:
        with open(tmp, "w") as f:
            np.savetxt(f, np.asarray(vertices, float), fmt="v %.6f %.6f %.6f")
            np.savetxt(f, np.asarray(faces, np.int64) + 1, fmt="f %d %d %d")


def export_sdf(scene: Scene, world_dir: str | os.PathLike, world_name: str = "ess_world") -> Path:
    """Writes world_dir/world.sdf and world_dir/meshes/*.obj; returns the SDF path."""
    world_dir = Path(world_dir)
    (world_dir / "meshes").mkdir(parents=True, exist_ok=True)
    used = {p.template for p in scene.objects}
    stems = mesh_file_names(sorted(used))
    for name, stem in stems.items():
        mesh: trimesh.Trimesh = scene.templates[name]
        write_obj(world_dir / "meshes" / f"{stem}.obj", mesh.vertices, mesh.faces)

    sdf = ET.Element("sdf", version=SDF_VERSION)
    world = _sub(sdf, "world", name=world_name)
    sun = _sub(world, "light", type="directional", name="sun")
    _sub(sun, "cast_shadows", "true")
    _sub(sun, "pose", _pose(0, 0, 10))
    _sub(sun, "diffuse", "0.8 0.8 0.8 1")
    _sub(sun, "specular", "0.2 0.2 0.2 1")
    _sub(sun, "direction", "-0.5 0.1 -0.9")

    # The ground plane sits under the shell's floor box so their surfaces never coincide.
    ground_z = min((p.box[0][2] - p.box[1][2] / 2 for p in scene.shell), default=0.0)
    ground = _sub(world, "model", name="ground_plane")
    _sub(ground, "static", "true")
    _sub(ground, "pose", _pose(0, 0, ground_z))

    def plane(g: ET.Element) -> None:
        pl = _sub(g, "plane")
        _sub(pl, "normal", "0 0 1")
        _sub(pl, "size", "1000 1000")

    _geometry_link(ground, "link", plane)

    for obj in scene.objects:
        pl = obj.placement
        model = _sub(world, "model", name=obj.name)
        _sub(model, "static", "true")
        _sub(model, "pose", _pose(pl.x, pl.y, pl.z, math.radians(pl.roll),
                                  math.radians(pl.pitch), math.radians(pl.yaw)))
        uri = f"meshes/{stems[obj.template]}.obj"
        _geometry_link(model, "link", lambda g, uri=uri: _sub(_sub(g, "mesh"), "uri", uri))

    if scene.shell:
        model = _sub(world, "model", name="shell")
        _sub(model, "static", "true")
        link = _sub(model, "link", name="link")
        for part in scene.shell:
            centre, extents = part.box
            for kind in ("visual", "collision"):
                el = _sub(link, kind, name=f"{part.name}_{kind}")
                _sub(el, "pose", _pose(*centre))
                size = " ".join(f"{v:.9g}" for v in extents)
                _sub(_sub(_sub(el, "geometry"), "box"), "size", size)

    ET.indent(sdf)
    path = world_dir / "world.sdf"
    with atomic_path(path) as tmp:
        ET.ElementTree(sdf).write(tmp, encoding="utf-8", xml_declaration=True)
    return path
