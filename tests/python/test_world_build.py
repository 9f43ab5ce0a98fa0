"""build_world on a small generated hall: every file, checked against independent geometry."""

import csv
import shutil
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import trimesh
from ess import _core
from ess.errors import InputError
from ess.keys import KEY_OFFSET, coord_to_key
from ess.maps import OCCUPIED, OccupancyMap
from ess.world import build as build_mod
from ess.world.build import build_world
from ess.world.layout import load_layout
from ess.world.reference import read_ply
from ess.world.sdf_pose import parse_pose
from ess.world.templates import load_template
from ess.world.truth import FREE, INTERIOR, load_truth

RES, DENSITY = 0.1, 2000.0
LAYOUT = """# hall: 6 5 3
# resolution: 0.1
# start: 1.0 1.0
name,x,y,z,roll,pitch,yaw,template,dx,dy,dz,dyaw
pedestal1,3.0,2.5,0,0,0,0,pedestal_b,,,,
closet1,1.0,4.0,0,0,0,90,closet_a,,,,
robot1,4.5,1.5,0,0,0,30,manipulator_g,0.1,-0.05,0,2
"""


def write_layout(folder, text=LAYOUT):
    path = folder / "hall.csv"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("world")
    layout_path = write_layout(tmp)
    report = build_world(layout_path, tmp / "out", density=DENSITY, seed=3, progress=False)
    return load_layout(layout_path), tmp / "out", report


def object_mesh(placement):
    return load_template(placement.template).apply_transform(placement.matrix())


def point_triangle_distance(points, mesh):
    """Distance of each point to the nearest triangle (all pairs; small meshes only)."""
    tri = mesh.triangles
    p = np.repeat(points, len(tri), axis=0)
    t = np.tile(tri, (len(points), 1, 1))
    d = np.linalg.norm(trimesh.triangles.closest_point(t, p) - p, axis=1)
    return d.reshape(len(points), len(tri)).min(axis=1)


def test_every_file_written(world):
    layout, out, report = world
    for name in ("scene.obj", "reference.ply", "model.bt", "reference_index.npz", "truth.npz",
                 "objects.csv", "world.sdf", "topview.png"):
        assert (out / name).stat().st_size > 0, name
    for t in {o.template for o in layout.objects}:
        assert (out / "meshes" / f"{t}.obj").is_file()
    assert set(report["timings_s"]) == set(build_mod.STAGES) | {"total"}
    assert report["counts"]["objects"] == 3 and report["counts"]["shell_parts"] == 6
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".out.")]


def test_reference_density_and_points_on_surfaces(world):
    layout, out, report = world
    points, ids = read_ply(out / "reference.ply")
    # Independent area: templates' own areas + the hall's inner boundary (only that is sampled).
    sx, sy, sz = layout.hall_size
    area = sum(load_template(o.template).area for o in layout.objects)
    area += 2 * (sx * sy + sx * sz + sy * sz)
    assert len(points) == pytest.approx(area * DENSITY, rel=0.02)
    assert report["counts"]["reference_points"] == len(points)
    assert set(np.unique(ids)) == {0, 1, 2, -1, -2, -3, -4, -5, -6}

    rng = np.random.default_rng(0)
    pick = rng.choice(len(points), 500, replace=False)
    p, i = points[pick].astype(float), ids[pick]
    scene = trimesh.load(out / "scene.obj", force="mesh")
    assert point_triangle_distance(p, scene).max() < 1e-6
    for k, placement in enumerate(layout.objects):  # each id names the right object
        if np.any(i == k):
            assert point_triangle_distance(p[i == k], object_mesh(placement)).max() < 1e-6
    shell = p[i < 0]  # shell points lie on the hall's boundary, inside its bounds
    on_face = np.isclose(shell, 0.0, atol=1e-6) | np.isclose(shell, [sx, sy, sz], atol=1e-6)
    assert on_face.any(axis=1).all()
    assert (shell > -1e-6).all() and (shell < np.array([sx, sy, sz]) + 1e-6).all()


def test_model_bt_holds_the_voxelized_scene(world):
    layout, out, report = world
    scene = trimesh.load(out / "scene.obj", force="mesh")
    keys = _core.voxelize_triangles(np.asarray(scene.vertices, float),
                                    np.asarray(scene.faces, np.int64), RES)
    model = OccupancyMap.read(out / "model.bt")
    assert model.resolution == pytest.approx(RES)
    assert len(model.occupied_centers()) == len(keys) == report["counts"]["model_voxels"]
    points, _ = read_ply(out / "reference.ply")
    occupied = model.states(points) == OCCUPIED
    # float32 storage can move a point by ~1e-7 across a voxel face; then the neighbour is hit.
    stray = points[~occupied].astype(float)
    assert len(stray) < 1e-3 * len(points)
    near = np.zeros(len(stray), bool)
    for axis in range(3):
        for sign in (-1, 1):
            q = stray.copy()
            q[:, axis] += sign * 1e-5
            near |= model.states(q) == OCCUPIED
    assert near.all()
    if shutil.which("convert_octree"):  # OctoMap's own tools read the file too
        r = subprocess.run(["convert_octree", str(out / "model.bt"), str(out.parent / "m.ot")],
                           capture_output=True, text=True)
        assert r.returncode == 0 and (out.parent / "m.ot").stat().st_size > 0, r.stderr


def test_truth_grid(world):
    layout, out, report = world
    t = load_truth(out / "truth.npz")
    with np.load(out / "truth.npz") as z:
        assert z["labels"].dtype == np.int8 and z["min_key"].dtype == np.int32
        np.testing.assert_allclose(z["origin"], (z["min_key"] - KEY_OFFSET) * RES)
        assert float(z["resolution"]) == RES
        assert int(z["n_occupied"]) == report["counts"]["model_voxels"]
        counts = np.bincount(z["labels"].ravel(), minlength=3)
        assert (int(z["n_free"]), int(z["n_interior"])) == (counts[0], counts[2])
    assert (t.labels == 1).sum() == report["counts"]["model_voxels"]
    # The grid spans the hall: its lower corner is at or below (0,0,0), its upper beyond.
    upper = t.origin + np.array(t.labels.shape) * RES
    assert (t.origin <= 1e-9).all() and (upper >= np.array(layout.hall_size) - 1e-9).all()

    def label_at(xyz):
        k = coord_to_key(xyz, RES) - t.min_key
        return t.labels[tuple(k)]

    assert label_at((1.0, 1.0, 1.0)) == FREE  # the start at sensor height
    assert label_at((5.5, 4.5, 2.5)) == FREE  # an open corner of the hall
    # Inside the pedestal (1.1 x 1.1 x 0.8 m at 3.0, 2.5): interior, unreachable.
    for xyz in [(3.0, 2.5, 0.4), (2.75, 2.25, 0.25), (3.25, 2.75, 0.55)]:
        assert label_at(xyz) == INTERIOR, xyz
    assert label_at((3.0, 2.5, 0.85)) == 1 or label_at((3.0, 2.5, 0.75)) == 1  # its top
    assert label_at((3.0, 2.5, 1.5)) == FREE  # above it
    assert label_at((3.0, 2.5, -0.15)) != FREE  # inside the floor slab: never free


def test_objects_csv(world):
    layout, out, report = world
    rows = list(csv.DictReader(open(out / "objects.csv")))
    assert [r["name"] for r in rows] == layout.names()
    assert list(rows[0]) == build_mod.OBJECTS_COLUMNS
    robot = rows[2]
    assert robot["kind"] == "manipulator" and robot["shifted"] == "1"
    assert [float(robot[c]) for c in ("dx", "dy", "dz", "dyaw")] == [0.1, -0.05, 0.0, 2.0]
    assert rows[0]["shifted"] == "0" and float(rows[1]["yaw"]) == 90.0
    for r, o in zip(rows, layout.objects):
        m = object_mesh(o)
        keys = _core.voxelize_triangles(np.asarray(m.vertices), np.asarray(m.faces, np.int64), RES)
        assert int(r["voxels"]) == len(keys) > 0


def test_world_sdf(world):
    layout, out, _ = world
    root = ET.parse(out / "world.sdf").getroot()
    assert root.tag == "sdf" and root.get("version") == "1.7"
    w = root.find("world")
    assert w.find("light[@name='sun']") is not None
    models = {m.get("name"): m for m in w.findall("model")}
    assert set(models) == set(layout.names()) | {"shell", "ground_plane"}
    for o in layout.objects:
        m = models[o.name]
        assert m.findtext("static") == "true"
        np.testing.assert_allclose(parse_pose(m.find("pose"), out), o.matrix(), atol=1e-8)
        uri = m.find("link/visual/geometry/mesh/uri").text
        assert (out / uri).is_file() and uri == f"meshes/{o.template}.obj"
    shell_boxes = models["shell"].findall("link/collision/geometry/box")
    assert len(shell_boxes) == 6


def test_topview_png(world):
    from PIL import Image

    _, out, _ = world
    assert (out / "topview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(out / "topview.png") as im:
        assert im.width >= 600 and im.height >= 400


def test_failed_build_leaves_nothing(tmp_path, monkeypatch):
    (tmp_path / "broken.obj").write_text("this is not a mesh\n")
    bad = write_layout(tmp_path, LAYOUT.replace("closet_a", "broken.obj"))
    with pytest.raises(InputError):
        build_world(bad, tmp_path / "new", density=100, progress=False)
    assert not (tmp_path / "new").exists()

    good = write_layout(tmp_path)
    old = tmp_path / "old"
    old.mkdir()
    (old / "marker.txt").write_text("previous build")

    def boom(*args, **kwargs):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(build_mod.topview, "plot_topview", boom)
    with pytest.raises(RuntimeError, match="disk on fire"):
        build_world(good, old, density=100, progress=False)
    assert [p.name for p in old.iterdir()] == ["marker.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.obj", "hall.csv", "old"]


def test_start_inside_an_object_is_an_input_error(tmp_path):
    text = LAYOUT.replace("# start: 1.0 1.0", "# start: 1.0 4.0")  # inside the closet
    with pytest.raises(InputError, match="start"):
        build_world(write_layout(tmp_path, text), tmp_path / "out", density=50, progress=False)
    assert not (tmp_path / "out").exists()


def test_layout_object_without_shell_at_other_resolution(tmp_path):
    layout = load_layout(write_layout(tmp_path))
    layout.shell = False
    report = build_world(layout, tmp_path / "out", resolution=0.2, density=200, progress=False)
    _, ids = read_ply(tmp_path / "out" / "reference.ply")
    assert ids.min() == 0 and report["counts"]["shell_parts"] == 0
    t = load_truth(tmp_path / "out" / "truth.npz")
    assert t.resolution == 0.2 and (t.labels == 1).sum() == report["counts"]["model_voxels"]
    assert OccupancyMap.read(tmp_path / "out" / "model.bt").resolution == pytest.approx(0.2)
    # No shell: the air reaches the grid's border, and only the machines' insides are interior.
    assert t.labels[0, 0, -1] == FREE and report["counts"]["truth"]["interior"] > 0
    root = ET.parse(tmp_path / "out" / "world.sdf").getroot()
    assert "shell" not in {m.get("name") for m in root.iter("model")}
