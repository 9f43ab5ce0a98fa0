"""Disturbed copies of a layout: the "real" hall whose objects are not where the twin says.

Thesis Table 4.3 moves a ratio of the objects (1/3, 2/3, 1) by N(0, sigma) with sigma = 0.01,
0.25, 1 m; §4.1.2 moves 9 chosen objects (3 manipulators, 4 lifters, 2 others) by 0.1-0.2 m
in x, y or both. Both move objects in the x-y plane only, without rotation (the shifted-object
classification of §3.6 works in x-y), so random shifts here leave z and yaw alone; explicit
shifts may carry a yaw change for other studies.

Which objects the ratio counts is a choice (`movable`):
- "equipment" (the default): factory equipment only. Fences, cable channels and pedestals are
  building structure (bolted or cast into the floor) and stay where the twin has them, so the
  planner is tested on what really gets moved in a hall: 1/3 of the sample hall's 94 machines,
  closets and stations is 31 objects.
- "all": every object of the layout counts, as the thesis' ratio did: its model had 254 objects
  after the fences and doors were removed (App. A.2), and the small version moved "around 80"
  of them (§4.3). 1/3 of factory_hall_open's 142 objects is 47, of factory_hall's 254 (112 of
  them fences) 85.
Either way a machine and the pedestal it stands on are one rigid body: whichever of the two is
shifted, the other follows with the same shift, so a machine never floats beside its pedestal
(when both are drawn, the machine's shift wins). Shifts may push an object into a neighbour or
a wall, as a wrongly placed machine could.

The ground truth of a disturbance (which objects moved, by how much) is the layout's shift
fields; `save_shifts` writes them as a small CSV beside the disturbed layout.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import InputError
from ..fileio import atomic_path
from .layout import Layout, Placement

STRUCTURE_KINDS = frozenset({"fence", "cable_channel", "pedestal"})
# Table 4.3: model version -> (ratio of shifted objects, sigma of the shift in m)
THESIS_VERSIONS = {"small": (1 / 3, 0.01), "medium": (2 / 3, 0.25), "big": (1.0, 1.0)}
CARRIER_RADIUS = 1.0  # m: a pedestal this close (x-y) under a raised object carries it
MOVABLE_RULES = ("equipment", "all")  # which objects the ratio counts (see the module doc)
SHIFTS_COLUMNS = ("name", "kind", "dx", "dy", "dyaw", "d")  # d = |(dx, dy)| in m


class ExplicitShift(NamedTuple):
    name: str
    dx: float
    dy: float
    dyaw: float = 0.0  # degrees


def movable_indices(layout: Layout, movable: str = "equipment") -> list[int]:
    """Objects a disturbance may choose: under "equipment" everything but structure (fences,
    channels, pedestals), under "all" every object."""
    if movable not in MOVABLE_RULES:
        raise InputError(f"expected one of {', '.join(MOVABLE_RULES)}, got '{movable}'",
                         field="movable")
    if movable == "all":
        return list(range(len(layout.objects)))
    return [i for i, o in enumerate(layout.objects) if o.kind not in STRUCTURE_KINDS]


def shift_count(ratio: float, n: int) -> int:
    """round(ratio * n), halves rounded up (Python's round() would round 0.5 to even)."""
    return int(math.floor(ratio * n + 0.5))


def _carriers(layout: Layout) -> dict[int, int]:
    """Object index -> index of the pedestal it stands on (raised objects only)."""
    pedestals = [i for i, o in enumerate(layout.objects) if o.kind == "pedestal"]
    if not pedestals:
        return {}
    xy = np.array([(layout.objects[i].x, layout.objects[i].y) for i in pedestals])
    out = {}
    for i, o in enumerate(layout.objects):
        if o.kind in STRUCTURE_KINDS or o.z <= 1e-6:
            continue
        d = np.hypot(xy[:, 0] - o.x, xy[:, 1] - o.y)
        if d.min() < CARRIER_RADIUS:
            out[i] = pedestals[int(d.argmin())]
    return out


def _moved(p: Placement, dx: float, dy: float, dyaw: float, pivot=None) -> Placement:
    """p shifted by (dx, dy) and turned by dyaw about `pivot` (default: its own origin)."""
    x, y = p.x, p.y
    if pivot is not None and dyaw:
        c, s = math.cos(math.radians(dyaw)), math.sin(math.radians(dyaw))
        rx, ry = x - pivot[0], y - pivot[1]
        x, y = pivot[0] + c * rx - s * ry, pivot[1] + s * rx + c * ry
    nx, ny = x + dx, y + dy
    old = p.shift or (0.0, 0.0, 0.0, 0.0)  # shifts add up: always relative to the reference
    shift = (old[0] + nx - p.x, old[1] + ny - p.y, old[2], old[3] + dyaw)
    return Placement(p.name, nx, ny, p.z, p.roll, p.pitch, p.yaw + dyaw, p.template, shift)


def disturb_layout(layout: Layout, ratio: float, sigma: float, rng: np.random.Generator,
                   explicit: list[ExplicitShift] | None = None,
                   movable: str = "equipment") -> Layout:
    """A copy of `layout` with round(ratio * N) of its N movable objects (`movable` rule, see
    the module doc), chosen by `rng`, shifted in x and y by N(0, sigma) each, then the explicit
    shifts added on top; a machine and its pedestal then move as one body."""
    if not (math.isfinite(ratio) and 0.0 <= ratio <= 1.0):
        raise InputError(f"ratio of shifted objects must be in [0, 1], got {ratio}", field="ratio")
    if not (math.isfinite(sigma) and sigma >= 0.0):
        raise InputError(f"sigma must be >= 0, got {sigma}", field="sigma")
    eligible = movable_indices(layout, movable)
    n = shift_count(ratio, len(eligible))
    chosen = np.sort(rng.choice(len(eligible), size=n, replace=False)) if n else []
    offsets = rng.normal(0.0, sigma, size=(n, 2))
    moves: dict[int, list[float]] = {}  # index -> [dx, dy, dyaw]
    for k, d in zip(chosen, offsets):
        moves[eligible[int(k)]] = [float(d[0]), float(d[1]), 0.0]
    index = {o.name: i for i, o in enumerate(layout.objects)}
    for e in explicit or []:
        if e.name not in index:
            raise InputError(f"explicit shift names unknown object '{e.name}'", field="explicit")
        m = moves.setdefault(index[e.name], [0.0, 0.0, 0.0])
        m[0], m[1], m[2] = m[0] + float(e.dx), m[1] + float(e.dy), m[2] + float(e.dyaw)
    # (move, pivot) per object; a carried body turns about the origin of the one that moved it
    final: dict[int, tuple[list[float], tuple[float, float] | None]] = {
        i: (m, None) for i, m in moves.items()}
    carriers = _carriers(layout)
    for i, j in carriers.items():  # a moved machine takes its pedestal along
        if i in moves:
            final[j] = (moves[i], (layout.objects[i].x, layout.objects[i].y))
    for i, j in carriers.items():  # a moved pedestal takes its (unmoved) machine along
        if i not in moves and j in final:
            final[i] = (final[j][0], final[j][1] or (layout.objects[j].x, layout.objects[j].y))
    objects = list(layout.objects)
    for i, ((dx, dy, dyaw), pivot) in final.items():
        objects[i] = _moved(layout.objects[i], dx, dy, dyaw, pivot=pivot)
    return dataclasses.replace(layout, objects=objects)


def shifts_path(layout_path: str | os.PathLike) -> Path:
    """Where the ground truth of a disturbed layout goes: `<stem>.shifts.csv` beside it."""
    layout_path = Path(layout_path)
    return layout_path.with_name(f"{layout_path.stem}.shifts.csv")


def save_shifts(layout: Layout, path: str | os.PathLike) -> int:
    """Writes every shifted object of `layout` (its shift relative to the reference twin) as
    CSV `name,kind,dx,dy,dyaw,d` (m, m, degrees, m) atomically; returns the row count."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(SHIFTS_COLUMNS)
    rows = [o for o in layout.objects if o.shift is not None]
    for o in rows:
        dx, dy, _, dyaw = o.shift
        writer.writerow([o.name, o.kind] + [repr(float(v)) for v in (dx, dy, dyaw,
                                                                       math.hypot(dx, dy))])
    with atomic_path(path) as tmp:
        tmp.write_text(out.getvalue(), encoding="utf-8")
    return len(rows)


def explicit_shifts_like_thesis(layout: Layout, rng: np.random.Generator, count: int = 9,
                                low: float = 0.1, high: float = 0.2) -> list[ExplicitShift]:
    """`count` explicit shifts as in §4.1.2: 3 manipulators, 4 lifters and others (scaled to
    `count`), each moved by +-U(low, high) m in x, in y, or in both."""
    if not 0.0 <= low <= high:
        raise InputError(f"need 0 <= low <= high, got {low}, {high}", field="explicit")
    eligible = movable_indices(layout)
    by_kind = {k: [i for i in eligible if layout.objects[i].kind == k]
               for k in ("manipulator", "lifter")}
    want = {"manipulator": round(count * 3 / 9), "lifter": round(count * 4 / 9)}
    picked: list[int] = []
    for kind, pool in by_kind.items():
        take = min(want[kind], len(pool), count - len(picked))
        picked += [pool[int(k)] for k in rng.choice(len(pool), size=take, replace=False)]
    rest = [i for i in eligible if i not in picked]
    others = [i for i in rest if layout.objects[i].kind not in by_kind] or rest
    take = min(count - len(picked), len(others))
    picked += [others[int(k)] for k in rng.choice(len(others), size=take, replace=False)]
    if len(picked) < count:  # too few manipulators / lifters / others: fill from any
        rest = [i for i in eligible if i not in picked]
        picked += [rest[int(k)] for k in rng.choice(len(rest), size=min(count - len(picked),
                                                                         len(rest)), replace=False)]
    shifts = []
    for i in sorted(picked):
        axes = rng.integers(3)  # 0: x, 1: y, 2: both
        mag = rng.uniform(low, high, size=2) * rng.choice((-1.0, 1.0), size=2)
        dx = float(mag[0]) if axes in (0, 2) else 0.0
        dy = float(mag[1]) if axes in (1, 2) else 0.0
        shifts.append(ExplicitShift(layout.objects[i].name, dx, dy, 0.0))
    return shifts
