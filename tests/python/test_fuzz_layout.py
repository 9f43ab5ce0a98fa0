"""Property-based tests of the layout reader (ess.world.layout.load_layout): corrupted CSV and
YAML layouts give a Layout or one clean InputError naming the file; mesh template paths that
leave the layout's folder are refused."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest
import yaml
from ess.errors import InputError
from ess.world.layout import Layout, Placement, load_layout, save_layout
from ess.world.paths import inside
from fuzzing import (
    any_input,
    check_cli_error,
    check_input_error,
    corrupt_document,
    fuzz_settings,
    run_main,
)
from hypothesis import given
from hypothesis import strategies as st

BOX = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
CSV = """\
# a comment line
# hall: 20.0 10.0 6.0
# origin: -1.0 -2.0 0.0
# resolution: 0.05
# start: 1.0 1.0
# shell: false
name,x,y,z,roll,pitch,yaw,template,dx,dy,dz,dyaw
robot1,3.0,4.0,0.5,0.0,0.0,90.0,manipulator_a,0.1,-0.2,0.0,3.0
holder1,8.0,3.0,0.0,0.0,0.0,0.0,car_body_holder_a,,,,
box1,12.0,5.0,0.0,0.0,0.0,-45.0,meshes/box.obj,,,,
"""


def _yaml_text() -> str:
    objects = [Placement("robot1", 3.0, 4.0, 0.5, 1.5, -2.25, 90.0, "manipulator_a"),
               Placement("closet 2", 5.0, 2.0, 0.0, 0.0, 0.0, -179.9, "closet_b",
                         shift=(0.1, -0.2, 0.0, 3.0)),
               Placement("box1", 7.0, 8.0, 0.0, 0.0, 0.0, 0.0, "meshes/box.obj")]
    layout = Layout(hall_size=(20.0, 10.0, 6.5), origin=(0.5, -1.0, 0.0), resolution=0.05,
                    start=(1.5, 0.5), shell=False, objects=objects)
    with tempfile.TemporaryDirectory() as tmp:
        save_layout(layout, Path(tmp) / "l.yaml")
        return (Path(tmp) / "l.yaml").read_text()


YAML = _yaml_text()


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz_layout")
    (path / "meshes").mkdir()
    (path / "meshes" / "box.obj").write_text(BOX)
    return path


def check_reads(path: Path) -> None:
    try:
        layout = load_layout(path)
    except Exception as err:  # noqa: BLE001 - the property is about every exception
        check_input_error(err, path)
        return
    assert isinstance(layout, Layout) and layout.base_dir == path.parent


def test_the_seeds_are_valid(folder):
    for name, text in (("l.csv", CSV), ("l.yaml", YAML)):
        (folder / name).write_text(text)
        assert len(load_layout(folder / name).objects) == 3


@fuzz_settings(150)
@given(data=any_input(CSV.encode()))
def test_corrupt_csv(folder, data):
    (folder / "fuzz.csv").write_bytes(data)
    check_reads(folder / "fuzz.csv")


@fuzz_settings(150)
@given(data=any_input(YAML.encode(), sep=" "))
def test_corrupt_yaml_text(folder, data):
    (folder / "fuzz.yaml").write_bytes(data)
    check_reads(folder / "fuzz.yaml")


@fuzz_settings(150)
@given(doc=corrupt_document(yaml.safe_load(YAML), keys=("size", "x", "template", "shift", 1)))
def test_corrupt_yaml_values(folder, doc):
    """The valid YAML layout with values (or keys) replaced at any depth."""
    (folder / "fuzz.yaml").write_text(yaml.safe_dump(doc, allow_unicode=True), encoding="utf-8")
    check_reads(folder / "fuzz.yaml")


# --- template paths that leave the layout's folder ----------------------------------------

def _with_template(template: str) -> str:
    return CSV.replace("meshes/box.obj", template)


@pytest.fixture(scope="module")
def escape(tmp_path_factory):
    """A layout folder inside a parent that holds a mesh outside it, and symlinks."""
    parent = tmp_path_factory.mktemp("escape")
    layout_dir = parent / "hall"
    (layout_dir / "meshes").mkdir(parents=True)
    (layout_dir / "meshes" / "box.obj").write_text(BOX)
    (parent / "outside.obj").write_text(BOX)
    (layout_dir / "meshes" / "link_out.obj").symlink_to(parent / "outside.obj")
    (layout_dir / "meshes" / "link_in.obj").symlink_to(layout_dir / "meshes" / "box.obj")
    (layout_dir / "dir_out").symlink_to(parent, target_is_directory=True)
    return layout_dir


@pytest.mark.parametrize("template", [
    "../outside.obj", "meshes/../../outside.obj", "{parent}/outside.obj", "meshes/link_out.obj",
    "dir_out/outside.obj", "dir_out/hall/meshes/../../outside.obj"])
def test_escaping_templates_are_refused(escape, template):
    template = template.format(parent=escape.parent)
    (escape / "l.csv").write_text(_with_template(template))
    with pytest.raises(InputError) as err:
        load_layout(escape / "l.csv")
    check_input_error(err.value, escape / "l.csv")
    assert "row 10" in str(err.value) and "field 'template'" in str(err.value)
    assert "outside" in str(err.value)


@pytest.mark.parametrize("template", [
    "meshes/box.obj", "./meshes/box.obj", "meshes/../meshes/box.obj", "meshes/link_in.obj",
    "{folder}/meshes/box.obj", "dir_out/hall/meshes/box.obj"])
def test_templates_inside_the_folder_are_accepted(escape, template):
    """Absolute paths into the folder, '..' that comes back, symlinks that stay inside (a
    symlink out and back in resolves inside too)."""
    template = template.format(folder=escape)
    (escape / "l.csv").write_text(_with_template(template))
    assert load_layout(escape / "l.csv").get("box1").template == template


segments = st.sampled_from(["..", ".", "meshes", "box.obj", "hall", "dir_out", "", "x",
                            "link_out.obj", "link_in.obj", "outside.obj", "..."])


@fuzz_settings(200)
@given(parts=st.lists(segments, min_size=1, max_size=7), absolute=st.booleans())
def test_adversarial_template_paths(escape, parts, absolute):
    """A path built of '..', symlinks and names is accepted exactly when it resolves inside
    the layout's folder to an existing mesh; refused ones name the row and the template."""
    template = "/".join(parts) + ("" if parts[-1].endswith(".obj") else "/box.obj")
    if absolute:
        template = str(escape) + "/" + template
    (escape / "l.csv").write_text(_with_template(template))
    target = escape / template
    # The oracle: os.path.realpath, independently of the reader's helper.
    real = os.path.realpath(target)
    ok_path = real == str(escape) or real.startswith(str(escape) + os.sep)
    try:
        layout = load_layout(escape / "l.csv")
    except InputError as err:
        check_input_error(err, escape / "l.csv")
        assert "row 10" in str(err)
        assert not (ok_path and target.is_file()), str(err)
        return
    assert ok_path and target.is_file() and inside(target, [escape])
    assert layout.get("box1").template == template


def test_cli_reports_a_corrupt_layout_in_one_line(tmp_path, capsys):
    """`ess world disturb` on a broken layout (PyYAML's message has several lines): exit
    status 2, one line, no traceback."""
    for name, text in (("bad.yaml", YAML.replace("objects:", "objects: [\n")),
                       ("bad.csv", CSV.replace("4.0,0.5", "4.0,1e309")),
                       ("esc.csv", _with_template("../../etc/passwd.obj"))):
        (tmp_path / name).write_text(text)
        result = run_main(capsys, "world", "disturb", tmp_path / name,
                          "-o", tmp_path / f"out_{name}")
        check_cli_error(result, tmp_path / name)
        assert not (tmp_path / f"out_{name}").exists()
