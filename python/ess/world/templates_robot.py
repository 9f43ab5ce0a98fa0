"""Industrial manipulators (KUKA-like six-axis arms), four sizes in two poses.

The thesis' template set held 8 manipulator versions (appendix A.2); here they are four sizes
modelled on the KR 16, KR 120, KR 210 and KR 360 families, each in a home pose (lower arm
upright, forearm level) and a work pose (reaching forward and down, as when welding).
The arm is built in its base frame with the A1 axis at (0,0) and reaching along +x;
`assemble` then centres the bounding box, and metadata["ess_anchor"] keeps where the A1 axis
ended up, so a layout generator can stand the base on a pedestal.
"""

from __future__ import annotations

import numpy as np
import trimesh

from .templates_parts import assemble, beam, box_on, cylinder_axis, cylinder_z

# Dimensions of the KR 210 R2700 class (scale 1.0), metres: from public data sheets,
# rounded; the other sizes are scaled copies.
_FOOT = (1.05, 0.95, 0.15)  # base frame footprint and height
_BASE_R, _BASE_H = 0.40, 0.35  # A1 base cylinder
_SHOULDER = (0.35, 0.80)  # A2 axis: forward offset, height
_LOWER, _UPPER = 1.15, 1.20  # lower arm (A2-A3), forearm (A3-wrist)

SIZES = {"s": 0.62, "m": 0.9, "l": 1.0, "xl": 1.18}
# pose: (lower arm tilt from vertical, forearm tilt below horizontal), degrees
POSES = {"home": (0.0, 0.0), "work": (12.0, 48.0)}
VARIANTS = {  # template name suffix -> (size, pose)
    "a": ("l", "home"), "b": ("l", "work"), "c": ("m", "home"), "d": ("m", "work"),
    "e": ("xl", "home"), "f": ("xl", "work"), "g": ("s", "home"), "h": ("s", "work"),
}


def _arm(scale: float, lower_tilt: float, fore_tilt: float) -> list[trimesh.Trimesh]:
    s = scale
    parts = [
        box_on((_FOOT[0] * s, _FOOT[1] * s, _FOOT[2] * s)),
        cylinder_z(_BASE_R * s, _BASE_H * s, z0=_FOOT[2] * s),
    ]
    z_turret = (_FOOT[2] + _BASE_H) * s
    # Turret (A1 carousel) with the A1 motor housing at its back.
    parts.append(box_on((0.88 * s, 0.72 * s, 0.42 * s), x=0.08 * s, z0=z_turret))
    parts.append(box_on((0.30 * s, 0.34 * s, 0.36 * s), x=-0.48 * s, y=0.05 * s,
                        z0=z_turret + 0.03 * s))
    shoulder = np.array([_SHOULDER[0] * s, 0.0, _SHOULDER[1] * s])
    parts.append(cylinder_axis(0.23 * s, shoulder - (0, 0.33 * s, 0), shoulder + (0, 0.31 * s, 0)))
    a2 = np.radians(lower_tilt)
    elbow = shoulder + _LOWER * s * np.array([np.sin(a2), 0.0, np.cos(a2)])
    parts.append(beam(shoulder, elbow, 0.30 * s, 0.36 * s))  # lower arm
    parts.append(cylinder_axis(0.20 * s, elbow - (0, 0.27 * s, 0), elbow + (0, 0.25 * s, 0)))
    # Gas-spring balancer from the turret's back to the lower arm, beside it (-y side).
    anchor = np.array([-0.25 * s, -0.36 * s, z_turret + 0.40 * s])
    on_arm = shoulder + 0.45 * _LOWER * s * np.array([np.sin(a2), 0, np.cos(a2)])
    parts.append(cylinder_axis(0.09 * s, anchor, on_arm + (0, -0.36 * s, 0)))
    a3 = np.radians(fore_tilt)
    ahead = np.array([np.cos(a3), 0.0, -np.sin(a3)])
    wrist = elbow + _UPPER * s * ahead
    # Forearm: the A4-A6 motor housing sticks out behind the elbow.
    parts.append(beam(elbow - 0.38 * s * ahead, wrist, 0.26 * s, 0.28 * s))
    parts.append(beam(elbow - 0.42 * s * ahead + (0, 0, 0.17 * s),
                      elbow - 0.05 * s * ahead + (0, 0, 0.17 * s), 0.34 * s, 0.22 * s))
    flange = wrist + 0.24 * s * ahead
    parts.append(cylinder_axis(0.11 * s, wrist, flange))
    # Spot-welding gun hanging from the flange.
    parts.append(beam(flange + (0, 0, 0.05 * s), flange - (0, 0, 0.42 * s), 0.16 * s, 0.30 * s))
    return parts


def build(variant: str) -> trimesh.Trimesh:
    size, pose = VARIANTS[variant]
    mesh = assemble(_arm(SIZES[size], *POSES[pose]),
                    {"ess_kind": "manipulator", "ess_size": size, "ess_pose": pose})
    # The A1 axis (base-frame origin) in template coordinates.
    off = mesh.metadata["ess_offset"]
    mesh.metadata["ess_anchor"] = (off[0], off[1])
    return mesh
