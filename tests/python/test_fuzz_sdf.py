"""Property-based tests of the SDF importer (ess.world.sdf_import.read_sdf_world): corrupted
world files, model files, model.config and meshes give an ImportedWorld or one clean
InputError naming a file; URIs that leave the world's folder and the model paths are
refused."""

from __future__ import annotations

import copy
import math
import os
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from ess.errors import InputError
from ess.world.sdf_import import ImportedWorld, import_sdf, read_sdf_world
from fuzzing import (
    any_input,
    check_cli_error,
    check_input_error,
    corrupt_bytes,
    fuzz_settings,
    nasty_text,
    run_main,
)
from hypothesis import given
from hypothesis import strategies as st

AWS = Path(__file__).resolve().parents[2] / ".." / "shared/data/real/aws_small_warehouse"
BUCKET = "aws_robomaker_warehouse_Bucket_01"  # the smallest real model (a 28 kB Collada mesh)
needs_aws = pytest.mark.skipif(not (AWS / "models" / BUCKET).is_dir(),
                               reason=f"real data absent: {AWS}")

# A real model included as the AWS worlds do (a world <model> wrapping an <include>), next to
# synthetic ones: a model file with frames, a relative mesh, primitives, <state> with scale.
WORLD = """<?xml version="1.0"?>
<sdf version="1.7"><world name="w">
  <frame name="dock"><pose>0 4 0 0 0 0</pose></frame>
  <model name="bucket_1"><include><uri>model://{bucket}</uri></include>
    <pose frame="">0.43 2.6 0 0 0 -1.563161</pose></model>
  <include><uri>model://crate</uri><name>a</name>
    <pose degrees="true" relative_to="dock">3 0 0 0 0 90</pose></include>
  <include><uri>model://crate</uri><name>b</name></include>
  <model name="ground"><static>true</static><link name="l"><visual name="v"><geometry>
    <box><size>12 10 0.1</size></box></geometry></visual></link>
    <pose>0 0 -0.05 0 0 0</pose></model>
  <model name="tri"><link name="l"><visual name="v"><geometry><mesh>
    <uri>meshes/tri.obj</uri><scale>2 1 1</scale></mesh></geometry></visual></link>
    <pose rotation_format="quat_xyzw">-3 -3 0 0 0 0.7071068 0.7071068</pose></model>
  <model name="pad"><link name="l"><visual name="v"><geometry>
    <cylinder><radius>0.5</radius><length>0.2</length></cylinder></geometry></visual>
    <visual name="s"><geometry><sphere><radius>0.2</radius></sphere></geometry></visual>
    </link><pose>-2 3 0 0 0 0</pose></model>
  <state world_name="w"><model name="b"><pose>2 -2 0 0 0 0</pose><scale>2 2 2</scale>
  </model></state>
</world></sdf>
"""
CRATE = """<sdf version="1.7"><model name="crate"><pose>0 0 0.5 0 0 0</pose>
  <frame name="mount"><pose>1 0 0 0 0 0</pose></frame>
  <link name="body"><pose relative_to="mount" degrees="true">0 0 0 0 0 90</pose>
    <visual name="v"><pose>0 0.5 0 0 0 0</pose>
      <geometry><box><size>1 0.5 0.5</size></box></geometry></visual>
  </link></model></sdf>"""
CRATE_CONFIG = "<model><name>crate</name><sdf version='1.7'>model.sdf</sdf></model>"
TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n"
RESOLUTION = 0.5  # coarse: the free-start search is most of an import's time


def make_world(folder: Path) -> Path:
    """folder/worlds/w.world with folder/models/{crate, the real bucket}, folder/worlds/meshes."""
    if folder.exists():
        shutil.rmtree(folder)
    (folder / "models" / "crate").mkdir(parents=True)
    (folder / "models" / "crate" / "model.sdf").write_text(CRATE)
    (folder / "models" / "crate" / "model.config").write_text(CRATE_CONFIG)
    bucket = AWS / "models" / BUCKET
    if bucket.is_dir():
        shutil.copytree(bucket, folder / "models" / BUCKET, copy_function=shutil.copyfile)
        for p in (folder / "models" / BUCKET).rglob("*"):  # the shared data are read-only
            p.chmod(0o755 if p.is_dir() else 0o644)
        (folder / "models" / BUCKET).chmod(0o755)
    (folder / "worlds" / "meshes").mkdir(parents=True)
    (folder / "worlds" / "meshes" / "tri.obj").write_text(TRI)
    world_text = WORLD.format(bucket=BUCKET)
    if not bucket.is_dir():  # without the real data, the synthetic rest still runs
        world_text = world_text.replace(f"model://{BUCKET}", "model://crate")
    (folder / "worlds" / "w.world").write_text(world_text)
    return folder / "worlds" / "w.world"


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    return make_world(tmp_path_factory.mktemp("fuzz_sdf") / "pkg")


def check_imports(world_path: Path, folder: Path) -> None:
    try:
        got = read_sdf_world(world_path, resolution=RESOLUTION)
    except Exception as err:  # noqa: BLE001 - the property is about every exception
        check_input_error(err, folder)
        assert str(err).startswith(str(folder)), str(err)  # a file of the world comes first
        return
    assert isinstance(got, ImportedWorld) and got.placements
    assert all(math.isfinite(v) for v in (*got.origin, *got.hall_size, *got.start))
    assert all(0 < s < math.inf for s in got.hall_size)


def test_the_seed_is_valid(world):
    got = read_sdf_world(world, resolution=RESOLUTION)
    assert [p["name"] for p in got.placements] == ["bucket_1", "a", "b", "ground", "tri", "pad"]


# --- XML-level corruption: elements, texts and attributes -----------------------------------

NUMBERS = ["0 0 0 0 0 0", "1 2 3", "nan 0 0 0 0 0", "1e309 0 0 0 0 0", "1e300 1e300 0 0 0 0",
           "0 0 0 0 0 0 0", "0 0 0 0 0 0 1", "1 1 1", "0 0 0", "1e-300 1 1", "-1 1 1", "1e200 1 1",
           "1e9 0 0 0 0 0", "0 0 1e15 0 0 0", "0 0 0 1e308 0 0"]
URIS = ["model://", "model://crate/../../../etc/passwd", "model://../models/crate", "/etc/passwd",
        "file:///etc/hostname", "../../../../etc/passwd.dae", "meshes/../../../w.world",
        "http://example.com/m.dae", "model://crate/model.sdf", "meshes/tri.obj", "meshes",
        "model://" + BUCKET + "/meshes/" + BUCKET + "_collision.DAE", "package://crate",
        "\x00", "model://crate/../crate"]
ATTRIBUTES = {"relative_to": ["dock", "mount", "body", "nowhere", "__model__", "world", "a"],
              "degrees": ["true", "1", "yes"], "rotation_format": ["quat_xyzw", "euler_rpy", ""],
              "name": ["", "a", "dock", "b", "::"], "attached_to": ["body", "x", "mount"],
              "meter": ["0", "nan", "-1", "1e300", "x"]}
VALUED = {"pose", "size", "radius", "length", "radii", "normal", "scale", "uri", "name", "sdf"}


@st.composite
def corrupt_xml(draw, text: str) -> str:
    """`text` (XML) with one to three elements deleted, duplicated, moved, emptied, or given
    another text or attribute."""
    root = ET.fromstring(text)
    for _ in range(draw(st.integers(1, 3))):
        pairs = [(parent, child) for parent in root.iter() for child in parent]
        valued = [(p, c) for p, c in pairs if c.tag in VALUED]
        if not pairs:
            break
        # Half of the edits hit an element whose text the importer reads.
        parent, elem = draw(st.sampled_from(valued if valued and draw(st.booleans()) else pairs))
        kind = draw(st.sampled_from(["delete", "duplicate", "move", "text", "text", "attribute",
                                     "clear"]))
        if kind == "delete":
            parent.remove(elem)
        elif kind == "duplicate":
            parent.append(copy.deepcopy(elem))
        elif kind == "move":
            parent.remove(elem)
            draw(st.sampled_from([p for p in root.iter()])).append(elem)
        elif kind == "text":  # numbers for numbers, URIs for URIs, and anything for any
            fitting = URIS if elem.tag in ("uri", "sdf") else NUMBERS
            text = draw(st.one_of(st.sampled_from(fitting), nasty_text))
            elem.text = text.replace("\x00", "")  # XML text cannot hold NUL
        elif kind == "attribute":
            name = draw(st.sampled_from(sorted(ATTRIBUTES)))
            elem.set(name, draw(st.sampled_from(ATTRIBUTES[name])))
        else:
            elem.clear()
    return ET.tostring(root, encoding="unicode")


@fuzz_settings(80)
@given(text=corrupt_xml(WORLD.format(bucket=BUCKET)))
def test_corrupt_world_xml(world, text):
    world.write_text(text)
    check_imports(world, world.parent.parent)


@fuzz_settings(40)
@given(text=corrupt_xml(CRATE))
def test_corrupt_model_file(world, text):
    make_world(world.parent.parent)
    (world.parent.parent / "models" / "crate" / "model.sdf").write_text(text)
    check_imports(world, world.parent.parent)


@fuzz_settings(40)
@given(data=st.one_of(any_input(WORLD.format(bucket=BUCKET).encode(), sep=" "),
                      st.binary(max_size=64)))
def test_corrupt_world_bytes(world, data):
    make_world(world.parent.parent)
    world.write_bytes(data)
    check_imports(world, world.parent.parent)


@needs_aws
@fuzz_settings(40)
@given(data=st.data())
def test_corrupt_model_config_and_meshes(world, data):
    """Byte-level damage to the real model's model.config, model.sdf or Collada mesh, or to
    the OBJ mesh beside the world."""
    folder = world.parent.parent
    make_world(folder)
    bucket = folder / "models" / BUCKET
    target = data.draw(st.sampled_from([bucket / "model.config", bucket / "model.sdf",
                                        bucket / "meshes" / f"{BUCKET}_visual.DAE",
                                        folder / "worlds" / "meshes" / "tri.obj"]))
    target.write_bytes(data.draw(corrupt_bytes(target.read_bytes())))
    check_imports(world, folder)


# --- URIs that leave the world's folder and the model paths ---------------------------------

def mesh_world(uri: str) -> str:
    return ("<?xml version='1.0'?><sdf version='1.7'><world name='w'><model name='m'><link "
            f"name='l'><visual name='v'><geometry><mesh><uri>{uri}</uri></mesh></geometry>"
            "</visual></link></model></world></sdf>")


@pytest.fixture(scope="module")
def escape(tmp_path_factory):
    """pkg/worlds/w.world, pkg/models/crate, and outside them pkg/secret/box.obj and
    symlinks into it."""
    pkg = make_world(tmp_path_factory.mktemp("escape") / "pkg").parent.parent
    (pkg / "secret").mkdir()
    (pkg / "secret" / "box.obj").write_text(TRI)
    (pkg / "worlds" / "meshes" / "out.obj").symlink_to(pkg / "secret" / "box.obj")
    (pkg / "models" / "crate" / "out").symlink_to(pkg / "secret", target_is_directory=True)
    (pkg / "models" / "linked").symlink_to(pkg / "secret", target_is_directory=True)
    (pkg / "secret" / "model.sdf").write_text(CRATE)
    return pkg


@pytest.mark.parametrize("uri", [
    "../secret/box.obj", "meshes/../../secret/box.obj", "{pkg}/secret/box.obj",
    "file://{pkg}/secret/box.obj", "meshes/out.obj", "model://crate/../../secret/box.obj",
    "model://crate/out/box.obj", "model://../secret/box.obj", "model://linked/box.obj"])
def test_escaping_mesh_uris_are_refused(escape, uri):
    world = escape / "worlds" / "esc.world"
    world.write_text(mesh_world(uri.format(pkg=escape)))
    with pytest.raises(InputError) as err:
        read_sdf_world(world, resolution=RESOLUTION)
    check_input_error(err.value, world)
    assert str(err.value).startswith(f"{world}: model 'm' link 'l' visual 'v' <mesh> <uri>")
    assert "outside" in str(err.value) or "model '..' not found" in str(err.value)


@pytest.mark.parametrize("uri", ["model://linked", "model://crate/out/model.sdf",
                                 "../secret/model.sdf", "model://crate/../../secret/model.sdf"])
def test_escaping_includes_are_refused(escape, uri):
    world = escape / "worlds" / "esc.world"
    world.write_text("<?xml version='1.0'?><sdf version='1.7'><world name='w'><include>"
                     f"<uri>{uri}</uri></include></world></sdf>")
    with pytest.raises(InputError, match="<include>.*outside") as err:
        read_sdf_world(world, resolution=RESOLUTION)
    check_input_error(err.value, world)


def test_a_model_config_pointing_outside_is_refused(escape, tmp_path):
    pkg = make_world(tmp_path / "pkg").parent.parent
    (tmp_path / "evil.sdf").write_text(CRATE)
    (pkg / "models" / "crate" / "model.config").write_text(
        "<model><name>crate</name><sdf version='1.7'>../../../evil.sdf</sdf></model>")
    with pytest.raises(InputError, match="model.config.*outside") as err:
        read_sdf_world(pkg / "worlds" / "w.world", resolution=RESOLUTION)
    check_input_error(err.value, pkg / "models" / "crate" / "model.config")


@pytest.mark.parametrize("uri", ["meshes/tri.obj", "./meshes/../meshes/tri.obj",
                                 "file://{pkg}/worlds/meshes/tri.obj",
                                 "{pkg}/worlds/meshes/tri.obj",
                                 "model://crate/../crate/model.sdf"])
def test_uris_inside_are_accepted(escape, uri):
    world = escape / "worlds" / "ok.world"
    if uri.startswith("model://"):
        world.write_text("<?xml version='1.0'?><sdf version='1.7'><world name='w'><include>"
                         f"<uri>{uri}</uri></include></world></sdf>")
    else:
        world.write_text(mesh_world(uri.format(pkg=escape)))
    assert len(read_sdf_world(world, resolution=RESOLUTION).placements) == 1


uri_parts = st.sampled_from(["..", ".", "meshes", "worlds", "models", "crate", "secret", "out",
                             "linked", "pkg", ""])


@fuzz_settings(150)
@given(parts=st.lists(uri_parts, max_size=6), scheme=st.sampled_from(["", "model://", "abs"]),
       leaf=st.sampled_from(["tri.obj", "box.obj", "out.obj"]))
def test_adversarial_mesh_uris(escape, parts, scheme, leaf):
    """A mesh URI of '..', symlinks and names is imported exactly when it resolves, inside
    the world's folder or a model path, to an existing mesh; else one InputError."""
    world = escape / "worlds" / "adv.world"
    rel = "/".join([*parts, leaf])
    if scheme == "model://":
        uri = "model://" + rel
        name, _, rest = rel.partition("/")
        target = escape / "models" / name / rest
        roots = [escape / "models"]
    else:
        uri = f"{escape}/{rel}" if scheme == "abs" else rel
        target = escape / rel if scheme == "abs" else escape / "worlds" / rel
        roots = [escape / "worlds", escape / "models"]
    world.write_text(mesh_world(uri))
    real = os.path.realpath(target)  # the oracle, independent of the importer's helper
    inside = any(real == str(r) or real.startswith(str(r) + os.sep) for r in roots)
    model_ok = scheme != "model://" or (
        name and ((escape / "models" / name / "model.config").is_file()
                  or (escape / "models" / name / "model.sdf").is_file()))
    try:
        got = read_sdf_world(world, resolution=RESOLUTION)
    except InputError as err:
        check_input_error(err, world)
        assert not (inside and model_ok and Path(real).is_file()), str(err)
        return
    assert inside and model_ok and Path(real).is_file() and len(got.placements) == 1


def test_real_warehouse_still_imports():
    """The whole AWS world is imported (model:// meshes resolved in its models/ folder)."""
    world = AWS / "worlds" / "no_roof_small_warehouse.world"
    if not world.is_file():
        pytest.skip(f"real data absent: {world}")
    assert len(read_sdf_world(world, resolution=0.5).placements) == 25


def test_cli_reports_a_corrupt_world_in_one_line(tmp_path, capsys):
    """`ess world import-sdf --no-build`: exit status 2, one line, no traceback."""
    world = make_world(tmp_path / "pkg")
    cases = {"truncated": WORLD.format(bucket=BUCKET)[:300],
             "escape": mesh_world("../../../../../etc/hostname.obj"),
             "huge pose": WORLD.format(bucket=BUCKET).replace("0 4 0 0 0 0", "1e300 4 0 0 0 0")}
    for name, text in cases.items():
        world.write_text(text)
        result = run_main(capsys, "world", "import-sdf", world, "-o", tmp_path / "out",
                          "--no-build")
        check_cli_error(result, world)
        assert not (tmp_path / "out").exists(), name


def test_import_writes_nothing_on_bad_input(tmp_path):
    world = make_world(tmp_path / "pkg")
    world.write_text(mesh_world("/etc/hostname.obj"))
    with pytest.raises(InputError):
        import_sdf(world, tmp_path / "out")
    assert not (tmp_path / "out").exists()
