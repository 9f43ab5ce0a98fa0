"""SDF world import on the real AWS small warehouse, checked against an independent reading
of the same XML and Collada files, plus small synthetic worlds for frames and errors."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh
from ess.errors import InputError
from ess.world import sdf_import
from ess.world.layout import load_layout
from ess.world.sdf_import import import_sdf, read_sdf_world
from scipy.spatial.transform import Rotation

AWS = Path(__file__).resolve().parents[2] / ".." / "shared/data/real/aws_small_warehouse"
WORLD = AWS / "worlds" / "no_roof_small_warehouse.world"
needs_aws = pytest.mark.skipif(not WORLD.is_file(), reason=f"real data absent: {WORLD}")


def pose(x=0.0, y=0.0, z=0.0, roll=0.0, pitch=0.0, yaw=0.0, degrees=False) -> np.ndarray:
    """SDF rpy: fixed axes x, y, z, i.e. Rz·Ry·Rx (scipy's lowercase 'xyz' is extrinsic)."""
    t = np.eye(4)
    t[:3, :3] = Rotation.from_euler("xyz", [roll, pitch, yaw], degrees=degrees).as_matrix()
    t[:3, 3] = (x, y, z)
    return t


def sdf_pose(elem) -> np.ndarray:
    return pose(*map(float, elem.findtext("pose", "0 0 0 0 0 0").split()))


def placed_bounds(pl: dict, mesh: trimesh.Trimesh) -> np.ndarray:
    m = pose(pl["x"], pl["y"], pl["z"], pl["roll"], pl["pitch"], pl["yaw"], degrees=True)
    v = np.asarray(mesh.vertices) @ m[:3, :3].T + m[:3, 3]
    return np.array([v.min(axis=0), v.max(axis=0)])


def expected_bounds() -> dict[str, np.ndarray]:
    """Instance name -> world AABB, straight from the files: wrapper · include · model ·
    link · visual poses, mesh <scale>, and the Collada <unit meter>."""
    out = {}  # (every include here is wrapped in a world <model> that poses it)
    for wrapper in ET.parse(WORLD).getroot().find("world").findall("model"):
        inc = wrapper.find("include")
        folder = AWS / "models" / inc.findtext("uri").strip().removeprefix("model://")
        sdf_file = folder / ET.parse(folder / "model.config").getroot().findtext("sdf").strip()
        model = ET.parse(sdf_file).getroot().find("model")
        base = sdf_pose(wrapper) @ sdf_pose(inc if inc.find("pose") is not None else model)
        points = []
        for link in model.findall("link"):
            for vis in link.findall("visual"):
                uri = vis.findtext("geometry/mesh/uri").strip().removeprefix("model://")
                dae = AWS / "models" / uri
                meter = float(re.search(r'<unit[^>]*meter="([^"]+)"', dae.read_text()).group(1))
                scale = vis.findtext("geometry/mesh/scale", "1 1 1").split()
                v = trimesh.load(dae, force="scene").to_mesh().vertices
                v = v * meter * np.array(scale, float)
                t = base @ sdf_pose(link) @ sdf_pose(vis)
                points.append(v @ t[:3, :3].T + t[:3, 3])
        v = np.vstack(points)
        out[wrapper.get("name")] = np.array([v.min(axis=0), v.max(axis=0)])
    return out


@pytest.fixture(scope="module")
def aws():
    return read_sdf_world(WORLD)


@needs_aws
def test_every_include_is_a_placement(aws):
    includes = ET.parse(WORLD).getroot().find("world").findall(".//include")  # comments skipped
    assert len(aws.placements) == len(includes) == 25
    wrappers = [m.get("name") for m in ET.parse(WORLD).getroot().find("world").findall("model")]
    assert [p["name"] for p in aws.placements] == wrappers
    # one template per distinct model, each centred in x-y with its bottom at z=0
    assert len(aws.templates) == len({i.findtext("uri") for i in includes}) == 12
    for mesh in aws.templates.values():
        lo, hi = mesh.bounds
        assert abs(lo[0] + hi[0]) < 1e-9 and abs(lo[1] + hi[1]) < 1e-9 and abs(lo[2]) < 1e-9


@needs_aws
def test_hall_bounds_units_and_free_start(aws):
    # Ground slab 14.0 x 20.92 m (walls 13.98 x 20.91) posed at z = -0.090092.
    sx, sy, sz = aws.hall_size
    assert abs(sx - 14.00) < 0.02 and abs(sy - 20.92) < 0.02
    np.testing.assert_allclose(aws.origin[:2], [-6.99, -10.45], atol=0.02)
    assert aws.origin[2] == pytest.approx(-0.090092, abs=1e-5)  # slab mesh dips 1.2 µm
    # Walls are 9.02 m; the ceiling lamp (posed at z=-4) tops out at ~10.02 m.
    assert 9.0 < sz < 10.5
    heights = {k.split("/")[-1]: m.extents[2] for k, m in aws.templates.items()}
    # Shelves are metres tall (centimetres taken as metres would make them 261 m).
    for shelf, low, high in (("ShelfD", 2, 4), ("ShelfE", 2, 4), ("ShelfF", 6, 7)):
        assert low < heights[f"aws_robomaker_warehouse_{shelf}_01_1.obj"] < high, shelf
    assert heights["aws_robomaker_warehouse_WallB_01_1.obj"] == pytest.approx(9.02, abs=0.01)
    assert aws.start == (0.0, 0.0)  # the origin is clear of every object in this world
    for pl in aws.placements:
        if any(k in pl["name"] for k in ("Ground", "Wall", "Lamp")):
            continue  # ground and walls span the hall; the lamp hangs at 8.5 m
        lo, hi = placed_bounds(pl, aws.templates[pl["template"]])
        assert not (lo[0] <= 0 <= hi[0] and lo[1] <= 0 <= hi[1]), pl["name"]


@needs_aws
def test_placed_meshes_land_where_gazebo_puts_them(tmp_path):
    """The written templates, placed by the written layout rows, give each model's world
    bounding box as computed straight from the SDF and Collada files."""
    path = import_sdf(WORLD, tmp_path / "aws")
    assert path == tmp_path / "aws" / "layout.csv" and path.is_file()
    loaded = load_layout(path)
    assert loaded.shell is False and len(loaded.objects) == 25
    expected = expected_bounds()
    for pl in loaded.objects:
        mesh = trimesh.load(Path(loaded.base_dir) / pl.template, force="mesh")
        got = placed_bounds(vars(pl), mesh)
        np.testing.assert_allclose(got, expected[pl.name], atol=1e-6, rtol=0, err_msg=pl.name)
        v = np.asarray(mesh.vertices) @ pl.matrix()[:3, :3].T + pl.matrix()[:3, 3]  # the contract
        np.testing.assert_allclose([v.min(axis=0), v.max(axis=0)], got, atol=1e-9)


# --- synthetic worlds: frames, model.config versions, primitives ------------------------

WORLD_OF = "<?xml version='1.0'?><sdf version='1.7'><world name='w'>{}</world></sdf>".format
BOX_MODEL = """<sdf version="1.7"><model name="crate"><pose>0 0 5 0 0 0</pose>
  <frame name="mount"><pose>1 0 0 0 0 0</pose></frame>
  <link name="body"><pose relative_to="mount" degrees="true">0 0 0 0 0 90</pose>
    <visual name="v"><pose degrees="true">0 2 0 0 0 0</pose>
      <geometry><box><size>2 1 0.5</size></box></geometry></visual>
    <collision name="c"><geometry><box><size>9 9 9</size></box></geometry></collision>
  </link></model></sdf>"""


def write_world(folder: Path, body: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "w.world").write_text(WORLD_OF(body))
    return folder / "w.world"


def test_frames_versions_and_include_pose_override(tmp_path):
    (crate := tmp_path / "models" / "crate").mkdir(parents=True)
    (crate / "model.sdf").write_text(BOX_MODEL)
    (crate / "old.sdf").write_text("<sdf version='1.4'><model name='crate'/></sdf>")
    (crate / "model.config").write_text("<model><name>crate</name><sdf version='1.4'>old.sdf</sdf>"
                                        "<sdf version='1.10'>model.sdf</sdf></model>")
    world = write_world(tmp_path / "worlds", """
      <include><uri>model://crate</uri><name>a</name>
        <pose degrees="true">10 0 0 0 0 90</pose></include>
      <include><uri>model://crate</uri><name>b</name></include>
      <model name="pad"><static>true</static><link name="l"><visual name="v"><geometry>
        <cylinder><radius>0.5</radius><length>0.2</length></cylinder></geometry></visual>
      </link><pose>0 -3 0 0 0 0</pose></model>""")
    w = read_sdf_world(world)
    got = {p["name"]: placed_bounds(p, w.templates[p["template"]]) for p in w.placements}
    # Box 2 x 1 x 0.5 at mount (1,0,0) · Rz(90°) · (0,2,0): x = 1 - 2, turned to 1 x 2.
    np.testing.assert_allclose(got["b"], [[-1.5, -1, 4.75], [-0.5, 1, 5.25]], atol=1e-9)
    # a: include pose replaces the model's (z=5 dropped), then Rz(90°) and x += 10.
    np.testing.assert_allclose(got["a"], [[9, -1.5, -0.25], [11, -0.5, 0.25]], atol=1e-9)
    np.testing.assert_allclose(got["pad"], [[-0.5, -3.5, -0.1], [0.5, -2.5, 0.1]], atol=1e-6)
    assert len(w.templates) == 2  # a and b share one template
    assert w.hall_size[2] == pytest.approx(5.25 - (-0.25))
    assert w.start == (0.0, 0.0)  # the origin is clear of the pad and of box a


def test_collada_units_scale_and_up_axis(tmp_path):
    dae = trimesh.exchange.dae.export_collada(trimesh.creation.box(extents=[100, 200, 300]))
    dae = dae.decode() if isinstance(dae, bytes) else dae
    dae = dae.replace("<up_axis>", '<unit meter="0.01" name="centimeter"/><up_axis>', 1)
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "box.dae").write_text(dae)
    world = write_world(tmp_path, f"""
      <model name="rel"><link name="l"><visual name="v"><geometry><mesh>
        <uri>meshes/box.dae</uri><scale>2 1 1</scale></mesh></geometry></visual></link></model>
      <model name="abs"><pose>5 0 0 0 0 0</pose><link name="l"><visual name="v"><geometry>
        <mesh><uri>file://{tmp_path}/meshes/box.dae</uri></mesh></geometry></visual></link>
      </model>""")
    # Gazebo applies <unit meter> and ignores <up_axis>: 100 cm -> 1 m, y stays y.
    def extents(**kw):
        w = read_sdf_world(world, **kw)
        return {p["name"]: w.templates[p["template"]].extents for p in w.placements}

    ext = extents()
    np.testing.assert_allclose(ext["rel"], [2, 2, 3], atol=1e-9)
    np.testing.assert_allclose(ext["abs"], [1, 2, 3], atol=1e-9)
    # On request, Y_UP is turned z-up as the COLLADA spec means it: y (2 m) becomes height.
    np.testing.assert_allclose(extents(honour_up_axis=True)["abs"], [1, 3, 2], atol=1e-9)


def test_model_path_env_state_and_world_frames(tmp_path, monkeypatch):
    (tmp_path / "lib" / "crate").mkdir(parents=True)
    (tmp_path / "lib" / "crate" / "model.sdf").write_text(BOX_MODEL)  # no model.config
    monkeypatch.setenv("GAZEBO_MODEL_PATH", str(tmp_path / "lib"))
    world = write_world(tmp_path / "w", """
      <frame name="dock"><pose>0 10 0 0 0 0</pose></frame>
      <model name="group"><pose relative_to="dock">1 0 0 0 0 0</pose>
        <include><uri>model://crate</uri><name>c1</name></include>
        <include><uri>model://crate</uri><name>c2</name><pose>0 5 0 0 0 0</pose></include>
      </model>
      <include><uri>model://crate</uri><name>big</name></include>
      <state world_name="w"><model name="big"><pose>0 0 0 0 0 0</pose><scale>2 2 2</scale>
      </model></state>""")
    w = read_sdf_world(world)
    got = {p["name"]: placed_bounds(p, w.templates[p["template"]]) for p in w.placements}
    assert list(got) == ["group::c1", "group::c2", "big"] and len(w.templates) == 2
    np.testing.assert_allclose(got["group::c1"], [[-0.5, 9, 4.75], [0.5, 11, 5.25]], atol=1e-9)
    np.testing.assert_allclose(got["group::c2"], [[-0.5, 14, -0.25], [0.5, 16, 0.25]], atol=1e-9)
    # <state> replaces the pose (z=5 gone) and scales the model about its origin.
    np.testing.assert_allclose(got["big"], [[-3, -2, -0.5], [-1, 2, 0.5]], atol=1e-9)


# --- errors: one clear InputError naming the file; nothing left behind ------------------

VISUAL = ("<model name='m'><link name='l'><visual name='v'><geometry>{}</geometry></visual>"
          "</link></model>")


@pytest.mark.parametrize("content, expected", [
    ("just some text\n", "not an XML file"),
    (bytes(range(256)) * 4, "not an XML file"),
    ("<robot name='r'><link name='l'/></robot>", "root element is <robot>; expected <sdf>"),
    (WORLD_OF("<light name='sun' type='directional'/>"), "no renderable geometry"),
    (WORLD_OF("<include><uri>model://no_such_model</uri></include>"),
     "<uri>model://no_such_model</uri>: model 'no_such_model' not found"),
    (WORLD_OF(VISUAL.format("<mesh><uri>meshes/gone.dae</uri></mesh>")),
     "visual 'v' <mesh> <uri>: 'meshes/gone.dae' resolves to"),
    (WORLD_OF(VISUAL.format("<box><size>1 1</size></box>")),
     "<box><size> '1 1': expected 3 positive numbers"),
])
def test_bad_input_raises_input_error_and_keeps_old_output(tmp_path, content, expected):
    bad = tmp_path / "bad.world"
    bad.write_bytes(content if isinstance(content, bytes) else content.encode())
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "keep.txt").write_text("old")
    with pytest.raises(InputError, match=re.escape(expected)) as err:
        import_sdf(bad, tmp_path / "out")
    assert str(err.value).startswith(str(bad))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.world", "out"]
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["keep.txt"]


def test_failure_while_writing_leaves_no_folder(tmp_path, monkeypatch):
    world = write_world(tmp_path, VISUAL.format("<box><size>1 1 1</size></box>"))

    def broken(path, mesh):
        path.write_text("partial")
        raise OSError("disk full")

    monkeypatch.setattr(sdf_import, "write_obj", broken)
    with pytest.raises(OSError):
        import_sdf(world, tmp_path / "out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.world"]
