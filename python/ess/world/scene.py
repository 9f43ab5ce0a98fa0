"""Layout -> scene: every template instanced by its placement, plus the hall's shell.

Object ids: a layout object's id is its row index in `layout.objects` (and in objects.csv);
the shell's parts have negative ids (SHELL_IDS), so `id >= 0` always means "a machine".

The shell is six closed boxes `shell_thickness` thick lying just *outside* the hall bounds
[origin, origin + hall_size]: floor below z0, roof above z1, walls beyond the x/y bounds. Each
box's inner face is exactly one face of the hall box, so the inner faces tile the hall's
boundary and the voxelized shell seals the inside; the boxes only meet along the hall's edges,
so no box surface is buried inside another. Only those inner faces are marked `sampled`: no
scan can see the rest of the shell, and it would double the shell's share of the reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from ess.world.templates import template_kind

# Negative ids of the shell parts (objects.csv rows use 0..N-1).
SHELL_IDS = {"floor": -1, "wall_xmin": -2, "wall_xmax": -3, "wall_ymin": -4, "wall_ymax": -5,
             "roof": -6}
DEFAULT_SHELL_THICKNESS = 0.2  # m: a few voxels at 0.05-0.1 m, thin next to the hall


@dataclass
class ScenePart:
    """One object (or shell part) in world coordinates."""

    id: int
    name: str
    template: str  # template name; "shell" for shell parts
    kind: str
    vertices: np.ndarray  # (V,3) float64, world frame
    faces: np.ndarray  # (F,3) int64, into this part's vertices
    sampled: np.ndarray  # (F,) bool: faces that go into the reference cloud
    placement: object | None = None  # the layout Placement; None for the shell
    box: tuple[np.ndarray, np.ndarray] | None = None  # shell: (centre, extents)

    @property
    def area(self) -> float:
        tri = self.vertices[self.faces]
        return float(0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                          axis=1).sum())


@dataclass
class Scene:
    objects: list[ScenePart]
    shell: list[ScenePart]
    templates: dict[str, trimesh.Trimesh] = field(default_factory=dict)

    @property
    def parts(self) -> list[ScenePart]:
        return self.objects + self.shell

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Whole scene as (vertices, faces, face_object_id int32, face_sampled bool)."""
        parts = self.parts
        offsets = np.cumsum([0] + [len(p.vertices) for p in parts])
        vertices = np.concatenate([p.vertices for p in parts]) if parts else np.zeros((0, 3))
        faces = np.concatenate([p.faces + o for p, o in zip(parts, offsets)]) if parts else \
            np.zeros((0, 3), np.int64)
        face_id = np.concatenate([np.full(len(p.faces), p.id, np.int32) for p in parts]) \
            if parts else np.zeros(0, np.int32)
        sampled = np.concatenate([p.sampled for p in parts]) if parts else np.zeros(0, bool)
        return vertices, faces, face_id, sampled

    def mesh(self) -> trimesh.Trimesh:
        """The whole scene as one mesh (vertices not merged, face order = arrays())."""
        vertices, faces, _, _ = self.arrays()
        return trimesh.Trimesh(vertices, faces, process=False)


def shell_parts(origin, hall_size, thickness: float = DEFAULT_SHELL_THICKNESS) -> list[ScenePart]:
    """The six shell boxes just outside [origin, origin + hall_size]."""
    lo = np.asarray(origin, float)
    hi = lo + np.asarray(hall_size, float)
    t = float(thickness)
    boxes = {  # name: (box min, box max, inward normal)
        "floor": ([lo[0], lo[1], lo[2] - t], [hi[0], hi[1], lo[2]], (0, 0, 1)),
        "wall_xmin": ([lo[0] - t, lo[1], lo[2]], [lo[0], hi[1], hi[2]], (1, 0, 0)),
        "wall_xmax": ([hi[0], lo[1], lo[2]], [hi[0] + t, hi[1], hi[2]], (-1, 0, 0)),
        "wall_ymin": ([lo[0], lo[1] - t, lo[2]], [hi[0], lo[1], hi[2]], (0, 1, 0)),
        "wall_ymax": ([lo[0], hi[1], lo[2]], [hi[0], hi[1] + t, hi[2]], (0, -1, 0)),
        "roof": ([lo[0], lo[1], hi[2]], [hi[0], hi[1], hi[2] + t], (0, 0, -1)),
    }
    parts = []
    for name, (bmin, bmax, inward) in boxes.items():
        bmin, bmax = np.asarray(bmin), np.asarray(bmax)
        centre, extents = (bmin + bmax) / 2, bmax - bmin
        box = trimesh.creation.box(extents=extents,
                                   transform=trimesh.transformations.translation_matrix(centre))
        sampled = box.face_normals @ np.asarray(inward, float) > 0.5
        parts.append(ScenePart(SHELL_IDS[name], name, "shell", "shell",
                               np.asarray(box.vertices, float), np.asarray(box.faces, np.int64),
                               sampled, None, (centre, extents)))
    return parts


def build_scene(layout, templates: dict[str, trimesh.Trimesh],
                shell_thickness: float = DEFAULT_SHELL_THICKNESS) -> Scene:
    """Instances `templates[placement.template]` at every placement of the layout."""
    objects = []
    for i, pl in enumerate(layout.objects):
        tmpl = templates[pl.template]
        m = np.asarray(pl.matrix(), float)
        vertices = np.asarray(tmpl.vertices, float) @ m[:3, :3].T + m[:3, 3]
        faces = np.asarray(tmpl.faces, np.int64)
        objects.append(ScenePart(i, pl.name, pl.template, template_kind(pl.template), vertices,
                                 faces, np.ones(len(faces), bool), pl))
    shell = shell_parts(layout.origin, layout.hall_size, shell_thickness) if layout.shell else []
    return Scene(objects, shell, dict(templates))
