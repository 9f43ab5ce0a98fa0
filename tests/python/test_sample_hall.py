"""The bundled sample worlds: appendix A.2 counts, sizes, no overlaps, a drivable hall."""

from __future__ import annotations

import collections
import itertools
from pathlib import Path

import numpy as np
import pytest
from ess.world.layout import Layout, load_layout, save_layout
from ess.world.sample_hall import factory_hall, sample_worlds
from ess.world.templates import footprint, make_template
from matplotlib.path import Path as Polygon
from scipy import ndimage

WORLDS = Path(__file__).resolve().parents[2] / "config" / "worlds"
A2_COUNTS = {"manipulator": 43, "car_body_holder": 8, "type_tag_reader": 8, "lifter": 4,
             "filtration_station": 3, "conveyor": 2}
ROBOT_RADIUS = 0.5  # half the length of the 1.0 x 0.7 m robot
BAND = (0.1, 0.9)  # the planner's projection band (§3.3.1): lower things are driven over


def _shapes(layout: Layout):
    """(footprint polygon, z range) of every object."""
    out = []
    for o in layout.objects:
        mesh = make_template(o.template)
        out.append((footprint(mesh, o.matrix()),
                    (o.z + mesh.bounds[0][2], o.z + mesh.bounds[1][2])))
    return out


def _overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Convex polygons overlap by more than 1 mm (separating-axis test)."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        pa, pb = a @ normals.T, b @ normals.T
        if np.any((pa.max(0) <= pb.min(0) + 1e-3) | (pb.max(0) <= pa.min(0) + 1e-3)):
            return False
    return True


def _distance(poly: np.ndarray, point) -> float:
    point = np.asarray(point, float)
    if Polygon(poly).contains_point(point):
        return 0.0
    a, b = poly, np.roll(poly, -1, axis=0)
    t = np.clip(np.einsum("ij,ij->i", point - a, b - a) / np.einsum("ij,ij->i", b - a, b - a),
                0, 1)
    return float(np.min(np.linalg.norm(a + t[:, None] * (b - a) - point, axis=1)))


def _drivable(layout: Layout, shapes, radius: float, res: float = 0.1):
    """Cells the robot centre may occupy and those connected to the start, on a grid."""
    nx, ny = (int(round(s / res)) for s in layout.hall_size[:2])
    x = layout.origin[0] + (np.arange(nx) + 0.5) * res
    y = layout.origin[1] + (np.arange(ny) + 0.5) * res
    gx, gy = np.meshgrid(x, y, indexing="ij")
    points = np.stack([gx.ravel(), gy.ravel()], axis=1)
    occupied = np.zeros(len(points), bool)
    for poly, (z0, z1) in shapes:
        if z1 > BAND[0] + 1e-9 and z0 < BAND[1]:
            occupied |= Polygon(poly).contains_points(points)
    clearance = ndimage.distance_transform_edt(~occupied.reshape(nx, ny)) * res
    (x0, y0), (sx, sy) = layout.origin[:2], layout.hall_size[:2]
    to_wall = np.minimum.reduce([gx - x0, x0 + sx - gx, gy - y0, y0 + sy - gy])
    free = (clearance > radius) & (to_wall > radius)
    labels, _ = ndimage.label(free)
    start = labels[int((layout.start[0] - layout.origin[0]) / res),
                   int((layout.start[1] - layout.origin[1]) / res)]
    assert start > 0, "the start itself is blocked"
    return free, labels == start, points


@pytest.fixture(scope="module", params=["factory_hall", "factory_hall_open", "factory_cell"])
def world(request):
    layout = load_layout(WORLDS / f"{request.param}.csv")
    return request.param, layout, _shapes(layout)


def test_committed_files_are_the_generator_output(tmp_path):
    worlds = sample_worlds()
    assert set(worlds) == {"factory_hall", "factory_hall_open", "factory_cell"}
    for name, (layout, comment) in worlds.items():
        save_layout(layout, tmp_path / f"{name}.csv", comment=comment)
        assert (tmp_path / f"{name}.csv").read_text() == (WORLDS / f"{name}.csv").read_text()


def test_open_hall_is_the_hall_without_fences():
    hall, open_hall = (load_layout(WORLDS / f"{n}.csv")
                       for n in ("factory_hall", "factory_hall_open"))
    fences = [o for o in hall.objects if o.kind == "fence"]
    assert len(fences) == 112 and len(open_hall.objects) == 254 - 112
    assert open_hall.objects == [o for o in hall.objects if o.kind != "fence"]  # names, poses
    assert (open_hall.hall_size, open_hall.resolution, open_hall.start, open_hall.shell) == \
        (hall.hall_size, hall.resolution, hall.start, hall.shell)
    assert factory_hall(fences=False).objects == open_hall.objects
    text = (WORLDS / "factory_hall_open.csv").read_text()
    assert text.startswith("# factory_hall_open: factory_hall without its fences")


def test_layout_comment_round_trip(tmp_path):
    layout = load_layout(WORLDS / "factory_cell.csv")
    for suffix in (".csv", ".yaml"):
        save_layout(layout, tmp_path / f"c{suffix}", comment="a note\nsecond line")
        text = (tmp_path / f"c{suffix}").read_text()
        assert text.startswith("# a note\n# second line\n")
        assert load_layout(tmp_path / f"c{suffix}").objects == layout.objects
    with pytest.raises(ValueError, match="header key"):
        save_layout(layout, tmp_path / "bad.csv", comment="start: 0 0")


def test_hall_counts_follow_appendix_a2():
    layout = load_layout(WORLDS / "factory_hall.csv")
    counts = collections.Counter(o.kind for o in layout.objects)
    assert {k: counts[k] for k in A2_COUNTS} == A2_COUNTS
    assert len(layout.objects) == 254
    assert set(counts) - set(A2_COUNTS) == {"closet", "pedestal", "cable_channel", "fence"}
    assert layout.hall_size == pytest.approx((50.0, 34.0, 10.0), rel=0.05)
    assert layout.resolution == 0.1 and layout.start == (2.0, 2.0) and layout.shell


def test_cell_model():
    layout = load_layout(WORLDS / "factory_cell.csv")
    counts = collections.Counter(o.kind for o in layout.objects)
    assert layout.hall_size == pytest.approx((15.0, 12.0, 10.0), rel=0.05)
    assert layout.resolution == 0.02 and 1 <= counts["car_body_holder"] <= 2
    assert counts["manipulator"] >= 4


def test_inside_the_hall(world):
    _, layout, shapes = world
    lo, hi = np.array(layout.origin), np.array(layout.origin) + layout.hall_size
    for o, (poly, (z0, z1)) in zip(layout.objects, shapes):
        assert np.all(poly >= lo[:2] + 0.05) and np.all(poly <= hi[:2] - 0.05), o.name
        assert z0 >= -1e-9 and z1 <= hi[2] - 1.0, o.name


def test_no_footprints_overlap(world):
    _, layout, shapes = world
    boxes = np.array([np.r_[p.min(0), p.max(0)] for p, _ in shapes])
    for i, j in itertools.combinations(range(len(shapes)), 2):
        if np.any(boxes[i, :2] >= boxes[j, 2:]) or np.any(boxes[j, :2] >= boxes[i, 2:]):
            continue
        if not _overlap(shapes[i][0], shapes[j][0]):
            continue
        # Only a robot on its pedestal may share floor area: one on top of the other.
        (za0, za1), (zb0, zb1) = shapes[i][1], shapes[j][1]
        stacked = abs(za0 - zb1) < 1e-6 or abs(zb0 - za1) < 1e-6
        kinds = {layout.objects[i].kind, layout.objects[j].kind}
        assert stacked and kinds == {"manipulator", "pedestal"}, \
            (layout.objects[i].name, layout.objects[j].name)


def test_raised_robots_stand_on_pedestals(world):
    _, layout, shapes = world
    pedestals = [(o, s) for o, s in zip(layout.objects, shapes) if o.kind == "pedestal"]
    for o in layout.objects:
        if o.kind != "manipulator" or o.z == 0.0:
            continue
        ax, ay = make_template(o.template).metadata["ess_anchor"]
        axis = (o.matrix() @ (ax, ay, 0.0, 1.0))[:2]
        under = [p for p, (poly, _) in pedestals if Polygon(poly).contains_point(axis)]
        assert len(under) == 1, o.name
        assert o.z == pytest.approx(make_template(under[0].template).metadata["ess_top"])


def test_start_is_free(world):
    _, layout, shapes = world
    assert min(_distance(poly, layout.start) for poly, _ in shapes) >= 0.7


def test_robot_drives_everywhere(world):
    name, layout, shapes = world
    free, reach, points = _drivable(layout, shapes, ROBOT_RADIUS)
    assert reach.sum() == free.sum()  # no free pocket the robot cannot get to
    near = points[reach.ravel()]
    for o, (poly, _) in zip(layout.objects, shapes):
        # every object can be scanned from within 2.5 m of its footprint
        d = np.min(np.linalg.norm(near - poly.mean(axis=0), axis=1))
        assert d - np.max(np.linalg.norm(poly - poly.mean(axis=0), axis=1)) < 2.5, o.name


def test_hall_aisles_are_wide():
    """With 1.5 m clearance (0.75 m each side) the robot still gets almost everywhere."""
    layout = load_layout(WORLDS / "factory_hall.csv")
    free, reach, _ = _drivable(layout, _shapes(layout), 0.75)
    assert reach.sum() >= 0.98 * free.sum()
