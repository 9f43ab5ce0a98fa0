"""Generator of the bundled sample worlds: `python -m ess.world.sample_hall [OUT_DIR]`
(default: config/worlds of this checkout).

factory_hall (about 50 x 34 x 10 m at 0.1 m, §4.2.1): a car-body welding line of two rows of
four fenced robotic cells either side of a central transfer zone (lifters, conveyors and
filtration stations), aisles around. Counts per kind follow appendix A.2: 43 manipulators,
8 car body holders, 8 type tag readers, 4 lifters, 3 filtration stations, 2 conveyors, and
closets, pedestals, cable channels and fences up to 254 objects. factory_cell (about 15 x 12
x 10 m at 0.02 m): one such cell, open at both ends, for cell-by-cell scanning. (The thesis'
experiments ran without fences, §4; drop the fence rows for that variant.)

A cell, in its own frame (car along x, the outer aisle at -y): the holder in the middle, four
manipulators on pedestals facing it from the long sides, one or two small floor-mounted ones at
its ends, a tag reader at the inlet, floor cable ducts behind the robots, fence sections with a
door in each long side and the robot controllers outside the outer fence. Robots stand back
from the holder by their reach, so no footprint overlaps, and every gap a 1.0 x 0.7 m robot
must pass is at least 1.5 m wide. The output is deterministic (fixed seed).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from .layout import Layout, Placement, save_layout
from .templates import make_template

SEED = 2021  # fixed: the committed CSVs must be reproducible
FENCE_LEN = {"a": 1.0, "b": 2.0, "c": 3.0}
FENCE_HALF = 0.075  # half the depth of a fence section's foot plates
GAP = 0.01  # between neighbouring fence sections, so none touches another
CLEAR = 0.25  # m between a robot's reach and the car body holder
SIDE_ROBOTS = ("manipulator_a", "manipulator_b", "manipulator_c", "manipulator_d")
END_ROBOTS = ("manipulator_g", "manipulator_h")
ROOT = Path(__file__).resolve().parents[3]


def _extent(template: str) -> tuple[float, float]:
    """(reach ahead of, reach behind) the A1 axis of a manipulator template, along its x."""
    m = make_template(template)
    ax = m.metadata["ess_anchor"][0]
    return float(m.bounds[1][0] - ax), float(ax - m.bounds[0][0])


class _Objects(list):
    def add(self, frame, name: str, template: str, x: float, y: float, yaw: float = 0.0,
            z: float = 0.0) -> None:
        """Places `template` so its anchor (a robot's A1 axis, else its centre) lands on the
        cell-frame point (x, y); frame = (cx, cy, cell yaw in degrees)."""
        cx, cy, cyaw = frame
        c, s = math.cos(math.radians(cyaw)), math.sin(math.radians(cyaw))
        wx, wy, wyaw = cx + c * x - s * y, cy + s * x + c * y, 180 - (180 - yaw - cyaw) % 360
        ax, ay = make_template(template).metadata.get("ess_anchor", (0.0, 0.0))
        c, s = math.cos(math.radians(wyaw)), math.sin(math.radians(wyaw))
        wx, wy = wx - (c * ax - s * ay), wy - (s * ax + c * ay)
        self.append(Placement(name, round(wx, 3), round(wy, 3), round(z, 4), 0.0, 0.0,
                              float(round(wyaw, 6)) + 0.0, template))


def _fence_run(objs, frame, prefix, fixed, a, b, along_x, pattern, start_no) -> int:
    """Fence sections from a to b (at x or y = fixed); '-' in `pattern` is the opening that
    takes the length left over, otherwise the leftover is spread over the gaps."""
    secs = [FENCE_LEN[t] for t in pattern if t != "-"]
    pairs = sum(1 for p, q in zip(pattern, pattern[1:]) if "-" not in (p, q))
    left = (b - a) - sum(secs) - GAP * pairs
    gap = GAP if "-" in pattern else GAP + left / max(pairs, 1)
    pos, n = a, start_no
    for i, t in enumerate(pattern):
        if t == "-":
            pos += left
            continue
        mid = pos + FENCE_LEN[t] / 2
        x, y = (mid, fixed) if along_x else (fixed, mid)
        objs.add(frame, f"{prefix}_fence{n:02d}", f"fence_{t}", x, y, 0.0 if along_x else 90.0)
        n += 1
        pos += FENCE_LEN[t] + (gap if i + 1 < len(pattern) and pattern[i + 1] != "-" else 0.0)
    return n


def add_cell(objs: _Objects, rng: np.random.Generator, k: int, frame, width: float,
             depth: float, end_robots: int, controllers_outside: bool = True,
             short_pattern: tuple[str, str] = ("cccb", "cccb")) -> None:
    """One robotic cell (see the module doc) centred on frame[:2], turned by frame[2]."""
    p = f"cell{k}"
    holder = str(rng.choice(["car_body_holder_a", "car_body_holder_b", "car_body_holder_c"]))
    hb = make_template(holder).bounds
    objs.add(frame, f"{p}_holder", holder, 0.0, 0.0)
    ahead, behind = max(_extent(t)[0] for t in SIDE_ROBOTS), max(_extent(t)[1] for t in SIDE_ROBOTS)
    off = hb[1][1] + CLEAR + ahead  # A1 axis of the side robots from the cell's centre line
    j = 1
    for x in (-1.5, 1.5):
        for side in (-1, 1):
            ped = str(rng.choice(["pedestal_a", "pedestal_b", "pedestal_c"]))
            objs.add(frame, f"{p}_pedestal{j}", ped, x, side * off)
            objs.add(frame, f"{p}_robot{j}", str(rng.choice(SIDE_ROBOTS)), x, side * off,
                     yaw=-90.0 * side, z=make_template(ped).metadata["ess_top"])
            j += 1
    for end in (1, -1)[:end_robots]:
        robot = str(rng.choice(END_ROBOTS))
        objs.add(frame, f"{p}_robot{j}", robot,
                 end * (hb[1][0] + CLEAR + _extent(robot)[0]), 0.0, yaw=90.0 + 90.0 * end)
        j += 1
    objs.add(frame, f"{p}_tag_reader", str(rng.choice(["type_tag_reader_a", "type_tag_reader_b"])),
             -width / 2 + 1.0, -2.0)
    duct_y = off + max(behind, 0.65) + 0.1 + 0.22  # behind the robots and their pedestals
    for n, side in enumerate((-1, 1), 1):
        objs.add(frame, f"{p}_channel{n}", "cable_channel_b", 0.0, side * duct_y)
    w, d = width / 2, depth / 2
    n = _fence_run(objs, frame, p, -d, -w, w, True, "c-cb", 1)  # outer side, door at x ~ -1
    n = _fence_run(objs, frame, p, d, -w, w, True, "c-cb", n)
    inner = d - FENCE_HALF - GAP  # short runs end just short of the long ones
    n = _fence_run(objs, frame, p, -w, -inner, inner, False, short_pattern[0], n)
    _fence_run(objs, frame, p, w, -inner, inner, False, short_pattern[1], n)
    if controllers_outside:  # robot controllers stand outside the fence, beside the door
        for n, x in enumerate((0.6, 1.6, 2.6), 1):
            closet = str(rng.choice(["closet_c", "closet_c", "closet_a"]))
            half = make_template(closet).bounds[1][1]
            objs.add(frame, f"{p}_closet{n}", closet, x, -d - FENCE_HALF - 0.05 - half)


def factory_hall(seed: int = SEED) -> Layout:
    rng = np.random.default_rng(seed)
    objs, width, depth = _Objects(), 9.8, 11.2
    six = set(rng.choice(8, size=3, replace=False).tolist())  # cells with a 6th robot (43)
    for k in range(8):
        row_b = k >= 4
        frame = (7.5 + 11.7 * (k % 4), 25.9 if row_b else 8.5, 180.0 if row_b else 0.0)
        add_cell(objs, rng, k + 1, frame, width, depth, 2 if k in six else 1)
    mid = (0.0, 17.2, 0.0)  # transfer zone between the rows, lifters at the conveyor ends
    for n, (x, t) in enumerate([(4.6, "lifter_a"), (17.8, "lifter_a"), (32.5, "lifter_b"),
                                (45.9, "lifter_a")], 1):
        objs.add(mid, f"lifter{n}", t, x, 0.0)
    objs.add(mid, "conveyor1", "conveyor_b", 11.2, 0.0)
    objs.add(mid, "conveyor2", "conveyor_b", 39.3, 0.0, yaw=180.0)
    objs.add(mid, "filtration1", "filtration_station_a", 1.45, 0.0, yaw=90.0)
    objs.add(mid, "filtration2", "filtration_station_b", 25.05, 0.0)
    objs.add(mid, "filtration3", "filtration_station_a", 48.75, 0.0, yaw=-90.0)
    for n, y in enumerate((5.0, 6.4), 1):  # electrical cabinets on the east wall
        objs.add((0.0, 0.0, 0.0), f"wall_closet{n}", "closet_b", 49.6, y, yaw=90.0)
    return Layout((50.0, 34.0, 10.0), 0.1, (2.0, 2.0), list(objs), base_dir=ROOT / "config/worlds")


def factory_cell(seed: int = SEED) -> Layout:
    rng = np.random.default_rng(seed + 1)
    objs = _Objects()
    # Depth 10.2 m leaves 0.9 m aisles in y: the robot passes through the cell instead, by
    # openings in its west and east fences.
    add_cell(objs, rng, 1, (7.5, 6.0, 0.0), 9.8, 10.2, 1, controllers_outside=False,
             short_pattern=("ca-ca", "cc-a"))
    for n, y in enumerate((4.5, 5.5, 6.5), 1):  # controllers in the east aisle
        objs.add((0.0, 0.0, 0.0), f"cell1_closet{n}", "closet_c", 14.4, y, yaw=90.0)
    return Layout((15.0, 12.0, 10.0), 0.02, (1.3, 1.3), list(objs),
                  base_dir=ROOT / "config/worlds")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else ROOT / "config" / "worlds"
    for name, layout in (("factory_hall", factory_hall()), ("factory_cell", factory_cell())):
        save_layout(layout, out / f"{name}.csv")
        print(f"{out / name}.csv: {len(layout.objects)} objects")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
