"""Disturbed layouts (Table 4.3, §4.1.2) on the bundled factory hall."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from ess.cli import main
from ess.errors import InputError
from ess.resources import config_path
from ess.world.disturb import (
    STRUCTURE_KINDS,
    THESIS_VERSIONS,
    ExplicitShift,
    disturb_layout,
    explicit_shifts_like_thesis,
    movable_indices,
    save_shifts,
    shift_count,
    shifts_path,
)
from ess.world.layout import Layout, Placement, load_layout, save_layout

HALL = config_path("worlds", "factory_hall.csv")
# 1/3, 2/3, all of the sample hall's 94 machines, closets, stations, or of all its 254 objects
DRAWN = {("equipment", "small"): 31, ("equipment", "medium"): 63, ("equipment", "big"): 94,
         ("all", "small"): 85, ("all", "medium"): 169, ("all", "big"): 254}


@pytest.fixture(scope="module")
def hall() -> Layout:
    return load_layout(HALL)


def _shifted(layout: Layout) -> list[str]:
    return [o.name for o in layout.objects if o.shift is not None]


def test_table_4_3_versions():
    assert THESIS_VERSIONS == {"small": (1 / 3, 0.01), "medium": (2 / 3, 0.25), "big": (1.0, 1.0)}


def test_same_seed_same_result(hall):
    a = disturb_layout(hall, 2 / 3, 0.25, np.random.default_rng(7))
    b = disturb_layout(hall, 2 / 3, 0.25, np.random.default_rng(7))
    c = disturb_layout(hall, 2 / 3, 0.25, np.random.default_rng(8))
    assert a.objects == b.objects
    assert a.objects != c.objects
    assert hall.objects == load_layout(HALL).objects  # the input is left alone


@pytest.mark.parametrize("version", sorted(THESIS_VERSIONS))
def test_moves_round_ratio_n_equipment(hall, version):
    ratio, sigma = THESIS_VERSIONS[version]
    moved = disturb_layout(hall, ratio, sigma, np.random.default_rng(1))
    eligible = [o for o in hall.objects if o.kind not in STRUCTURE_KINDS]
    assert len(eligible) == len(movable_indices(hall)) == 94
    expected = math.floor(ratio * len(eligible) + 0.5)
    assert shift_count(ratio, len(eligible)) == expected
    shifted = {o.name: o for o in moved.objects if o.shift is not None}
    assert sum(o.kind not in STRUCTURE_KINDS for o in shifted.values()) == expected
    by_name = {o.name: o for o in hall.objects}
    for o in moved.objects:
        ref = by_name[o.name]
        if o.kind in ("fence", "cable_channel"):
            assert o == ref  # structure never moves
        if o.shift is None:
            assert o == ref
            continue
        dx, dy, dz, dyaw = o.shift
        assert (o.x - dx, o.y - dy) == pytest.approx((ref.x, ref.y), abs=1e-12)
        assert (dz, dyaw, o.z, o.yaw) == (0.0, 0.0, ref.z, ref.yaw)  # x-y only (§4.1.2)


def test_pedestal_goes_with_its_robot(hall):
    moved = disturb_layout(hall, 1.0, 0.25, np.random.default_rng(3))
    robots = {o.name: o for o in moved.objects if o.kind == "manipulator" and o.z > 0}
    assert len(robots) == 32
    for o in moved.objects:
        if o.kind != "pedestal":
            continue
        robot = robots[o.name.replace("pedestal", "robot")]
        assert o.shift == pytest.approx(robot.shift, abs=1e-12)


def test_empirical_sigma():
    # 400 closets in a big hall: 800 shift components
    objects = [Placement(f"c{i}", 5.0 + (i % 20) * 4.0, 5.0 + (i // 20) * 4.0, 0.0, 0.0, 0.0,
                         0.0, "closet_a") for i in range(400)]
    layout = Layout((100.0, 100.0, 5.0), 0.1, (1.0, 1.0), objects)
    moved = disturb_layout(layout, 1.0, 0.25, np.random.default_rng(11))
    d = np.array([o.shift[:2] for o in moved.objects]).ravel()
    assert len(d) >= 200
    assert abs(d.std() - 0.25) < 0.2 * 0.25
    assert abs(d.mean()) < 3 * 0.25 / math.sqrt(len(d))


def test_thesis_explicit_shifts(hall):
    shifts = explicit_shifts_like_thesis(hall, np.random.default_rng(5))
    kinds = [hall.get(s.name).kind for s in shifts]
    assert len(shifts) == 9 and len(set(s.name for s in shifts)) == 9
    assert kinds.count("manipulator") == 3 and kinds.count("lifter") == 4
    assert not set(kinds) & STRUCTURE_KINDS
    for s in shifts:
        moved_axes = [abs(v) for v in (s.dx, s.dy) if v != 0.0]
        assert moved_axes and all(0.1 <= v <= 0.2 for v in moved_axes) and s.dyaw == 0.0
    moved = disturb_layout(hall, 0.0, 0.25, np.random.default_rng(0), explicit=shifts)
    equipment = [o for o in moved.objects if o.shift is not None and o.kind != "pedestal"]
    assert sorted(o.name for o in equipment) == sorted(s.name for s in shifts)
    for s in shifts:
        o, ref = moved.get(s.name), hall.get(s.name)
        assert o.shift == pytest.approx((s.dx, s.dy, 0.0, 0.0))
        assert (o.x, o.y) == pytest.approx((ref.x + s.dx, ref.y + s.dy))


def test_explicit_yaw_and_accumulation(hall, tmp_path):
    once = disturb_layout(hall, 0.0, 0.0, np.random.default_rng(0),
                          [ExplicitShift("lifter1", 0.1, 0.0, 5.0)])
    twice = disturb_layout(once, 0.0, 0.0, np.random.default_rng(0),
                           [ExplicitShift("lifter1", 0.05, -0.2)])
    o = twice.get("lifter1")
    assert o.shift == pytest.approx((0.15, -0.2, 0.0, 5.0))  # relative to the reference
    assert o.yaw == pytest.approx(hall.get("lifter1").yaw + 5.0)
    save_layout(twice, tmp_path / "moved.csv")  # the shift survives the file
    assert load_layout(tmp_path / "moved.csv").get("lifter1") == o


def test_bad_arguments(hall):
    rng = np.random.default_rng(0)
    with pytest.raises(InputError, match="no_such_robot"):
        disturb_layout(hall, 0.0, 0.1, rng, [ExplicitShift("no_such_robot", 0.1, 0.1)])
    with pytest.raises(InputError, match="ratio"):
        disturb_layout(hall, 1.5, 0.1, rng)
    with pytest.raises(InputError, match="sigma"):
        disturb_layout(hall, 0.5, -1.0, rng)


def _partner(name: str) -> str | None:
    """The sample hall's robot <-> pedestal pairs (cellK_robotJ stands on cellK_pedestalJ)."""
    for a, b in (("_robot", "_pedestal"), ("_pedestal", "_robot")):
        if a in name:
            return name.replace(a, b)
    return None


@pytest.mark.parametrize("movable", ["equipment", "all"])
@pytest.mark.parametrize("version", sorted(THESIS_VERSIONS))
def test_counts_per_version_and_rule(hall, version, movable):
    ratio, sigma = THESIS_VERSIONS[version]
    eligible = movable_indices(hall, movable)
    assert len(eligible) == {"equipment": 94, "all": 254}[movable]
    n = shift_count(ratio, len(eligible))
    assert n == DRAWN[movable, version]
    moved = disturb_layout(hall, ratio, sigma, np.random.default_rng(21), movable=movable)
    # the same draw by hand: the chosen objects plus the partner each takes along
    drawn = np.random.default_rng(21).choice(len(eligible), size=n, replace=False)
    names = {hall.objects[eligible[int(k)]].name for k in drawn}
    partners = {_partner(m) for m in names} - {None}
    partners &= set(hall.names())  # floor-mounted end robots have no pedestal
    assert set(_shifted(moved)) == names | partners
    robots = {o.name: o for o in moved.objects if o.kind == "manipulator" and o.z > 0}
    for o in moved.objects:
        if o.kind == "pedestal" and o.shift is not None:  # one rigid body with its robot
            assert robots[_partner(o.name)].shift == pytest.approx(o.shift, abs=1e-12)
    kinds = {o.kind for o in moved.objects if o.shift is not None}
    assert ("fence" in kinds) == (movable == "all")


@pytest.mark.parametrize("version", ["medium", "big"])
def test_shift_spread_follows_the_version(hall, version):
    ratio, sigma = THESIS_VERSIONS[version]
    moved = disturb_layout(hall, ratio, sigma, np.random.default_rng(5))
    d = np.array([o.shift[:2] for o in moved.objects
                  if o.shift is not None and o.kind != "pedestal"]).ravel()  # pedestals repeat
    assert len(d) == 2 * DRAWN["equipment", version]
    assert abs(d.std() - sigma) < 0.3 * sigma  # 126 / 188 samples: a 3-sigma bound is ~20 %


def test_bad_movable_rule(hall):
    with pytest.raises(InputError, match="movable"):
        disturb_layout(hall, 0.5, 0.1, np.random.default_rng(0), movable="fences")


def test_shifts_file_is_the_layout_ground_truth(hall, tmp_path):
    moved = disturb_layout(hall, 2 / 3, 0.25, np.random.default_rng(2),
                           [ExplicitShift("lifter1", 0.1, 0.0, 5.0)], movable="all")
    path = shifts_path(tmp_path / "medium.csv")
    assert path == tmp_path / "medium.shifts.csv"
    assert save_shifts(moved, path) == len(_shifted(moved))
    with path.open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["name", "kind", "dx", "dy", "dyaw", "d"]
    assert [r["name"] for r in rows] == _shifted(moved)
    for r in rows:
        o = moved.get(r["name"])
        dx, dy, dyaw, dist = (float(r[c]) for c in ("dx", "dy", "dyaw", "d"))
        assert r["kind"] == o.kind
        assert (dx, dy, dyaw) == (o.shift[0], o.shift[1], o.shift[3])  # exact: repr round-trip
        assert dist == pytest.approx(math.hypot(dx, dy), abs=1e-12)
    assert float(next(r for r in rows if r["name"] == "lifter1")["dyaw"]) == 5.0


def test_cli_version_writes_layout_and_ground_truth(tmp_path, capsys):
    outs = [tmp_path / "a" / "big.csv", tmp_path / "b" / "big.csv"]
    for out in outs:
        assert main(["world", "disturb", str(HALL), "-o", str(out), "--version", "big",
                     "--movable", "all", "--seed", "9"]) == 0
    printed = capsys.readouterr().out
    assert "254 of 254 objects moved" in printed and "rule 'all'" in printed
    for name in ("big.csv", "big.shifts.csv"):  # same seed, same files
        assert (outs[0].parent / name).read_bytes() == (outs[1].parent / name).read_bytes()
    expect = disturb_layout(load_layout(HALL), 1.0, 1.0, np.random.default_rng(9), movable="all")
    assert load_layout(outs[0]).objects == expect.objects
    with (outs[0].parent / "big.shifts.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 254

    assert main(["world", "disturb", str(HALL), "-o", str(tmp_path / "s.csv"),
                 "--version", "small", "--seed", "9"]) == 0
    assert "rule 'equipment': 31 of 94 drawn" in capsys.readouterr().out


@pytest.mark.parametrize("extra", [["--ratio", "0.5"], ["--sigma", "0.1"]])
def test_cli_version_excludes_ratio_and_sigma(tmp_path, capsys, extra):
    out = tmp_path / "m.csv"
    assert main(["world", "disturb", str(HALL), "-o", str(out), "--version", "medium",
                 *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--version" in err[0] and "--ratio/--sigma" in err[0]
    assert not out.exists() and not shifts_path(out).exists()


def test_counts_on_the_open_hall():
    """The fence-free hall the experiments use: the same 94 pieces of equipment, 142 objects."""
    open_hall = load_layout(config_path("worlds", "factory_hall_open.csv"))
    ratio, sigma = THESIS_VERSIONS["small"]
    for movable, eligible, drawn in (("equipment", 94, 31), ("all", 142, 47)):
        assert len(movable_indices(open_hall, movable)) == eligible
        assert shift_count(ratio, eligible) == drawn
        moved = disturb_layout(open_hall, ratio, sigma, np.random.default_rng(3), movable=movable)
        assert drawn <= len(_shifted(moved)) <= drawn + 32  # + pedestals / robots carried along
