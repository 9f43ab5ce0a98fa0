"""Welding-line equipment: car body holders, type tag readers, lifters, filtration stations
and conveyors. Long axes run along x; dimensions are those of typical body-in-white lines."""

from __future__ import annotations

import numpy as np
import trimesh

from .templates_parts import assemble, beam, box_on, cylinder_axis, cylinder_z


def car_body_holder(length: float, width: float, body: bool) -> trimesh.Trimesh:
    """Welding jig: two rails on legs, cross members, clamp towers; optionally a body shell."""
    parts, rail_z, ry = [], 0.70, width / 2 - 0.08
    for y in (-ry, ry):
        parts.append(box_on((length, 0.16, 0.20), y=y, z0=rail_z))
        for x in np.linspace(-length / 2 + 0.3, length / 2 - 0.3, 4):
            parts.append(box_on((0.30, 0.30, 0.02), x=x, y=y))  # floor plate
            parts.append(box_on((0.14, 0.14, rail_z - 0.02), x=x, y=y, z0=0.02))
        for x in (-length / 2 + 0.55, 0.05, length / 2 - 0.55):  # clamp towers
            parts.append(box_on((0.20, 0.22, 0.58), x=x, y=y, z0=rail_z + 0.20))
            parts.append(box_on((0.12, 0.30, 0.10), x=x, y=y * 0.82, z0=rail_z + 0.66))
    for x in np.linspace(-length / 2 + 0.9, length / 2 - 0.9, 3):
        parts.append(box_on((0.12, 2 * ry - 0.12, 0.12), x=x, z0=rail_z + 0.03))
    if body:  # a car body shell clamped in the jig: underbody, greenhouse
        parts.append(box_on((length - 0.45, width - 0.22, 0.78), x=0.01, z0=1.03))
        parts.append(box_on((0.52 * length, width - 0.42, 0.55), x=-0.22, z0=1.81))
    return assemble(parts, {"ess_kind": "car_body_holder"})


def type_tag_reader(height: float, reach: float) -> trimesh.Trimesh:
    """RFID/type-tag reader: a pole on a foot plate with the read head on an arm."""
    parts = [box_on((0.40, 0.40, 0.02)), box_on((0.10, 0.10, height - 0.02), z0=0.02)]
    parts.append(box_on((reach, 0.08, 0.08), x=reach / 2 + 0.03, z0=height - 0.12))
    parts.append(box_on((0.14, 0.22, 0.26), x=reach + 0.05, z0=height - 0.40))
    return assemble(parts, {"ess_kind": "type_tag_reader"})


def lifter(sx: float, sy: float, height: float) -> trimesh.Trimesh:
    """Vertical car-body lifter: four columns, a top frame, a carriage and a drive unit."""
    parts, c = [], 0.30
    cx, cy = sx / 2 - c / 2, sy / 2 - c / 2
    for x in (-cx, cx):
        for y in (-cy, cy):
            parts.append(box_on((c, c, height - 0.02), x=x, y=y))
    top = height - 0.32
    for y in (-cy, cy):
        parts.append(box_on((sx - 2 * c + 0.02, 0.22, 0.30), y=y, z0=top))
    for x in (-cx, cx):
        parts.append(box_on((0.22, sy - 2 * c + 0.02, 0.30), x=x, z0=top))
    parts.append(box_on((sx - 2 * c - 0.04, sy - 2 * c - 0.04, 0.25), z0=0.42 * height))
    parts.append(box_on((0.9, 0.7, 0.5), x=0.11, y=0.03, z0=top + 0.30))  # drive on the frame
    return assemble(parts, {"ess_kind": "lifter"})


def filtration_station(sx: float, sy: float, sz: float, cartridges: int) -> trimesh.Trimesh:
    """Welding-fume filtration unit: cabinet, fan housing, exhaust duct, filter cartridges."""
    parts = [box_on((sx - 0.08, sy - 0.08, 0.12)), box_on((sx, sy, sz - 0.12), z0=0.12)]
    parts.append(box_on((0.8, 0.7, 0.45), x=-sx / 4, z0=sz))
    parts.append(cylinder_z(0.25, 0.9, x=sx / 4, y=0.03, z0=sz))
    for i in range(cartridges):  # standing beside the cabinet along +y
        x = (i - (cartridges - 1) / 2) * 0.7
        parts.append(cylinder_z(0.28, 0.75 * sz, x=x, y=sy / 2 + 0.33))
    return assemble(parts, {"ess_kind": "filtration_station"})


def conveyor(length: float, width: float = 1.2, belt_z: float = 0.8) -> trimesh.Trimesh:
    """Roller conveyor for car-body skids: side frames on legs, rollers, a drive motor."""
    parts, ry = [], width / 2 - 0.06
    for y in (-ry, ry):
        parts.append(box_on((length, 0.12, 0.20), y=y, z0=belt_z - 0.20))
        for x in np.linspace(-length / 2 + 0.1, length / 2 - 0.1, int(length / 1.5) + 2):
            parts.append(box_on((0.10, 0.10, belt_z - 0.19), x=x, y=y))  # into the frame
    for x in np.arange(-length / 2 + 0.25, length / 2 - 0.2, 0.5):
        parts.append(cylinder_axis(0.045, (x, -ry + 0.03, belt_z - 0.04),
                                   (x, ry - 0.03, belt_z - 0.04)))
    parts.append(box_on((0.45, 0.35, 0.35), x=length / 2 - 0.6, y=-ry - 0.22, z0=0.15))
    parts.append(beam((length / 2 - 0.6, -ry - 0.06, 0.32), (length / 2 - 0.6, -ry + 0.05, 0.32),
                      0.12, 0.12))
    return assemble(parts, {"ess_kind": "conveyor"})


BUILDERS = {
    "car_body_holder_a": lambda: car_body_holder(4.8, 2.0, body=False),
    "car_body_holder_b": lambda: car_body_holder(4.8, 2.0, body=True),
    "car_body_holder_c": lambda: car_body_holder(4.2, 1.8, body=False),
    "type_tag_reader_a": lambda: type_tag_reader(1.6, 0.35),
    "type_tag_reader_b": lambda: type_tag_reader(1.1, 0.25),
    "lifter_a": lambda: lifter(3.0, 2.6, 5.0),
    "lifter_b": lambda: lifter(3.4, 2.8, 6.0),
    "filtration_station_a": lambda: filtration_station(2.0, 1.2, 2.2, cartridges=0),
    "filtration_station_b": lambda: filtration_station(2.4, 1.4, 2.5, cartridges=3),
    "conveyor_a": lambda: conveyor(6.0),
    "conveyor_b": lambda: conveyor(10.0),
    "conveyor_c": lambda: conveyor(12.0, width=1.4),
}
