"""Hall furniture and structure: closets, pedestals, cable channels and safety fences."""

from __future__ import annotations

import numpy as np
import trimesh

from .templates_parts import assemble, box_on


def closet(sx: float, sy: float, sz: float, cooler: bool = False) -> trimesh.Trimesh:
    """Control cabinet: plinth, body, roof cap; a robot controller carries a cooling unit."""
    parts = [box_on((sx - 0.04, sy - 0.04, 0.10)), box_on((sx, sy, sz - 0.15), z0=0.10),
             box_on((sx + 0.03, sy + 0.03, 0.05), z0=sz - 0.05)]
    if cooler:
        parts.append(box_on((0.5 * sx, 0.6 * sy, 0.30), x=0.01, z0=sz))
    return assemble(parts, {"ess_kind": "closet"})


def pedestal(side: float, height: float) -> trimesh.Trimesh:
    """Concrete robot pedestal with a steel top plate; metadata["ess_top"] is its height,
    where a manipulator's base stands."""
    parts = [box_on((side, side, height - 0.03)),
             box_on((side - 0.06, side - 0.06, 0.03), z0=height - 0.03)]
    mesh = assemble(parts, {"ess_kind": "pedestal"})
    mesh.metadata["ess_top"] = float(mesh.bounds[1][2])
    return mesh


def cable_channel(length: float, width: float, height: float) -> trimesh.Trimesh:
    """Floor cable duct under a cover plate: below 0.1 m, so it stays under the planner's
    projection band (z >= 0.1 m) and a robot drives over it."""
    parts = [box_on((length, width, height - 0.01)),
             box_on((length - 0.02, width + 0.04, 0.01), z0=height - 0.01)]
    return assemble(parts, {"ess_kind": "cable_channel"})


def fence(length: float, height: float = 2.0) -> trimesh.Trimesh:
    """Safety-fence section along x: posts on foot plates, a mesh panel raised 0.15 m off the
    floor, as machine-guarding fences are (the panel is one thin closed box)."""
    post, foot = 0.06, 0.15
    n_posts = 2 if length <= 2.05 else 3
    xs = np.linspace(-length / 2 + foot / 2, length / 2 - foot / 2, n_posts)
    parts = []
    for x in xs:
        parts.append(box_on((foot, foot, 0.01), x=x))
        parts.append(box_on((post, post, height - 0.01), x=x, z0=0.01))
    for x0, x1 in zip(xs[:-1], xs[1:]):  # panels reach 5 mm into the posts
        parts.append(box_on((x1 - x0 - post + 0.01, 0.02, height - 0.25), x=(x0 + x1) / 2,
                            z0=0.15))
    return assemble(parts, {"ess_kind": "fence"})


BUILDERS = {
    "closet_a": lambda: closet(0.8, 0.6, 2.0),
    "closet_b": lambda: closet(1.2, 0.6, 2.0),
    "closet_c": lambda: closet(0.8, 0.5, 1.2, cooler=True),
    "pedestal_a": lambda: pedestal(1.0, 0.5),
    "pedestal_b": lambda: pedestal(1.1, 0.8),
    "pedestal_c": lambda: pedestal(1.3, 0.3),
    "cable_channel_a": lambda: cable_channel(3.0, 0.30, 0.07),
    "cable_channel_b": lambda: cable_channel(6.0, 0.40, 0.08),
    "cable_channel_c": lambda: cable_channel(1.5, 0.30, 0.06),
    "fence_a": lambda: fence(1.0),
    "fence_b": lambda: fence(2.0),
    "fence_c": lambda: fence(3.0),
}
