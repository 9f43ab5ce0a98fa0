"""Closed primitives the procedural templates are assembled from.

Every part is a closed box or cylinder; a template is their concatenation (vertices not
merged), so each part stays watertight on its own. Builders take care that no two parts
share a vertex position exactly, so the template stays watertight even when a loader merges
coincident vertices.
"""

from __future__ import annotations

import numpy as np
import trimesh

T = trimesh.transformations
SECTIONS = 24  # cylinder facets: round enough at 2 cm voxels, few faces


def box(extents, centre, yaw_deg: float = 0.0) -> trimesh.Trimesh:
    """Axis-aligned (or yawed) box with the given extents (dx, dy, dz) around `centre`."""
    m = T.translation_matrix(centre) @ T.rotation_matrix(np.radians(yaw_deg), (0, 0, 1))
    return trimesh.creation.box(extents=extents, transform=m)


def box_on(extents, x: float = 0.0, y: float = 0.0, z0: float = 0.0) -> trimesh.Trimesh:
    """Box standing at height z0 (its bottom), centred at (x, y)."""
    return box(extents, (x, y, z0 + extents[2] / 2))


def cylinder_z(radius: float, height: float, x: float = 0.0, y: float = 0.0,
               z0: float = 0.0) -> trimesh.Trimesh:
    """Vertical cylinder standing at height z0."""
    return trimesh.creation.cylinder(radius, height, sections=SECTIONS,
                                     transform=T.translation_matrix((x, y, z0 + height / 2)))


def cylinder_axis(radius: float, p0, p1) -> trimesh.Trimesh:
    """Cylinder from point p0 to point p1."""
    return trimesh.creation.cylinder(radius, segment=np.array([p0, p1], float),
                                     sections=SECTIONS)


def beam(p0, p1, width: float, depth: float) -> trimesh.Trimesh:
    """Box from p0 to p1 (its long axis), `width` across horizontally, `depth` in the plane
    spanned by the axis and z (for a vertical beam: extent along y, then x)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    ex = axis / length
    side = np.cross((0.0, 0.0, 1.0), ex)
    if np.linalg.norm(side) < 1e-9:  # vertical beam: any horizontal side axis will do
        side = np.array([0.0, 1.0, 0.0])
    ey = side / np.linalg.norm(side)
    ez = np.cross(ex, ey)
    m = np.eye(4)
    m[:3, :3] = np.column_stack([ex, ey, ez])
    m[:3, 3] = (p0 + p1) / 2
    return trimesh.creation.box(extents=(length, width, depth), transform=m)


def assemble(parts: list[trimesh.Trimesh], metadata: dict | None = None) -> trimesh.Trimesh:
    """Concatenates closed parts and moves the result: bounding-box centre in x-y to (0,0),
    bottom to z=0 (appendix A.3). metadata["ess_offset"] is the applied shift, so a builder
    can find a point it designed in the original frame (e.g. a robot's base axis)."""
    vertices = np.concatenate([p.vertices for p in parts])
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
    faces = np.concatenate([p.faces + o for p, o in zip(parts, offsets)])
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    shift = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    vertices = vertices + shift
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.metadata.update(metadata or {})
    mesh.metadata["ess_offset"] = tuple(float(s) for s in shift)
    return mesh

