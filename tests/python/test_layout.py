"""Layout files: exact CSV/YAML round trips, the pose convention, one clear error per bad row."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from ess.errors import InputError
from ess.world.layout import Layout, Placement, load_layout, save_layout
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[2]

GOOD = """\
# hall: 20.0 10.0 6.0
# origin: -1.0 -2.0 0.0
# resolution: 0.05
# start: 1.0 1.0
# shell: false
name,x,y,z,roll,pitch,yaw,template
robot1,3.0,4.0,0.5,0.0,0.0,90.0,manipulator_a
holder1,8.0,3.0,0.0,0.0,0.0,0.0,car_body_holder_a
fence1,12.0,5.0,0.0,0.0,0.0,-45.0,fence_b
"""  # object rows are lines 7, 8, 9


def _layout() -> Layout:
    objects = [
        Placement("robot1", 0.1 + 0.2, 1e-7, 0.5, 1.5, -2.25, 123.456789012345, "manipulator_a"),
        Placement("closet,with comma", 5.0, 2.0, 0.0, 0.0, 0.0, -179.9, "closet_b",
                  shift=(0.1234567890123, -0.2, 0.0, 3.0)),
        Placement("fence1", 7.0, 8.0, 0.0, 0.0, 0.0, 0.0, "fence_c"),
    ]
    return Layout(hall_size=(20.0, 10.0, 6.5), origin=(0.5, -1.0, 0.0), resolution=0.05,
                  start=(1.5, 0.5), shell=False, objects=objects)


@pytest.mark.parametrize("suffix", [".csv", ".yaml", ".yml"])
def test_round_trip_is_exact(tmp_path, suffix):
    original = _layout()
    path = tmp_path / f"hall{suffix}"
    save_layout(original, path)
    loaded = load_layout(path)
    assert loaded.base_dir == tmp_path
    assert dataclasses.replace(loaded, base_dir=original.base_dir) == original
    save_layout(loaded, tmp_path / f"again{suffix}")  # and the text is stable
    assert (tmp_path / f"again{suffix}").read_text() == path.read_text()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp left


def test_shift_columns_only_when_shifted(tmp_path):
    layout = _layout()
    save_layout(layout, tmp_path / "a.csv")
    assert "name,x,y,z,roll,pitch,yaw,template,dx,dy,dz,dyaw" in (tmp_path / "a.csv").read_text()
    plain = dataclasses.replace(layout, objects=[dataclasses.replace(o, shift=None)
                                                 for o in layout.objects])
    save_layout(plain, tmp_path / "b.csv")
    assert "dx" not in (tmp_path / "b.csv").read_text()


def test_reads_a_hand_written_file(tmp_path):
    (tmp_path / "l.csv").write_text(GOOD)
    layout = load_layout(tmp_path / "l.csv")
    assert layout.hall_size == (20.0, 10.0, 6.0) and layout.origin == (-1.0, -2.0, 0.0)
    assert layout.resolution == 0.05 and layout.start == (1.0, 1.0) and layout.shell is False
    assert layout.names() == ["robot1", "holder1", "fence1"]
    assert layout.get("fence1").yaw == -45.0 and layout.get("robot1").kind == "manipulator"


def test_defaults_for_optional_header_keys(tmp_path):
    text = "\n".join(line for line in GOOD.splitlines()
                     if not line.startswith(("# origin", "# shell")))
    (tmp_path / "l.csv").write_text(text)
    layout = load_layout(tmp_path / "l.csv")
    assert layout.origin == (0.0, 0.0, 0.0) and layout.shell is True


def test_matrix_is_fixed_axis_roll_pitch_yaw():
    p = Placement("a", 1.0, 2.0, 3.0, 10.0, -20.0, 30.0, "closet_a")
    m = p.matrix()
    expected = Rotation.from_euler("xyz", [10.0, -20.0, 30.0], degrees=True).as_matrix()
    np.testing.assert_allclose(m[:3, :3], expected, atol=1e-12)
    rz = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    ry = Rotation.from_euler("y", -20, degrees=True).as_matrix()
    rx = Rotation.from_euler("x", 10, degrees=True).as_matrix()
    np.testing.assert_allclose(m[:3, :3], rz @ ry @ rx, atol=1e-12)
    np.testing.assert_allclose(m[:3, 3], (1.0, 2.0, 3.0))
    turned = Placement("b", 0, 0, 0, 0, 0, 90.0, "closet_a").matrix()
    np.testing.assert_allclose(turned[:3, :3] @ (1, 0, 0), (0, 1, 0), atol=1e-12)


def _replace_line(lineno: int, new: str) -> str:
    lines = GOOD.splitlines()
    lines[lineno - 1] = new
    return "\n".join(lines) + "\n"


BAD_CSV = [  # (case, file text, row in the message or None, text in the message)
    ("columns", _replace_line(8, "holder1,8.0,3.0,0.0,0.0,0.0,car_body_holder_a"), 8, "columns"),
    ("non-numeric", _replace_line(7, "robot1,3.0,four,0.5,0,0,90,manipulator_a"), 7, "'y'"),
    ("nan", _replace_line(9, "fence1,nan,5.0,0.0,0.0,0.0,0.0,fence_b"), 9, "'x'"),
    ("inf", _replace_line(8, "holder1,8.0,3.0,inf,0.0,0.0,0.0,car_body_holder_a"), 8, "'z'"),
    ("template", _replace_line(9, "fence1,12,5,0,0,0,0,fence_zz"), 9, "fence_zz"),
    ("mesh missing", _replace_line(9, "fence1,12,5,0,0,0,0,meshes/none.obj"), 9, "none.obj"),
    ("duplicate", _replace_line(9, "robot1,12,5,0,0,0,0,fence_b"), 9, "duplicate"),
    ("resolution", _replace_line(3, "# resolution: 0"), 3, "resolution"),
    ("hall size", _replace_line(1, "# hall: 20 -1 6"), 1, "hall"),
    ("hall count", _replace_line(1, "# hall: 20 10"), 1, "hall"),
    ("start", _replace_line(4, "# start: 30.0 1.0"), 4, "start"),
    ("shell", _replace_line(5, "# shell: maybe"), 5, "shell"),
    ("column row", _replace_line(6, "name,x,y,z,yaw,template"), 6, "column row"),
    ("missing key", _replace_line(3, "# a comment"), None, "resolution"),
    ("shift", GOOD.replace("template\n", "template,dx,dy,dz,dyaw\n").replace(
        "fence_b\n", "fence_b,0.1,x,0,0\n").replace("_a\n", "_a,,,,\n"), 9, "'dy'"),
]


@pytest.mark.parametrize("case,text,row,needle", BAD_CSV, ids=[c[0] for c in BAD_CSV])
def test_bad_csv_names_file_and_row(tmp_path, case, text, row, needle):
    path = tmp_path / "bad_layout.csv"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load_layout(path)
    message = str(err.value)
    assert "bad_layout.csv" in message and needle in message
    if row is not None:
        assert f"row {row}" in message and err.value.row == row


def test_mesh_template_next_to_the_file(tmp_path):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "box.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "l.csv").write_text(_replace_line(9, "fence1,12,5,0,0,0,0,meshes/box.obj"))
    assert load_layout(tmp_path / "l.csv").get("fence1").template == "meshes/box.obj"


def test_bad_yaml(tmp_path):
    save_layout(_layout(), tmp_path / "l.yaml")
    text = (tmp_path / "l.yaml").read_text()
    broken = text.replace("template: fence_c", "template: fence_zz")
    (tmp_path / "bad.yaml").write_text(broken)
    line = next(i for i, s in enumerate(broken.splitlines(), 1) if "fence_zz" in s)
    with pytest.raises(InputError, match=rf"bad.yaml: row {line}: field 'template'"):
        load_layout(tmp_path / "bad.yaml")
    (tmp_path / "bad.yaml").write_text(text.replace("x: 7.0", "x: seven"))
    with pytest.raises(InputError, match="field 'x'"):
        load_layout(tmp_path / "bad.yaml")
    (tmp_path / "bad.yaml").write_text("hall: {size: [1, 2\nobjects: [")
    with pytest.raises(InputError, match="bad.yaml: not valid YAML"):
        load_layout(tmp_path / "bad.yaml")
    (tmp_path / "bad.yaml").write_text("- just\n- a list\n")
    with pytest.raises(InputError, match="bad.yaml"):
        load_layout(tmp_path / "bad.yaml")


def test_unknown_extension_and_missing_file(tmp_path):
    with pytest.raises(InputError, match="unknown layout file type"):
        load_layout(tmp_path / "hall.txt")
    with pytest.raises(InputError, match="unknown layout file type"):
        save_layout(_layout(), tmp_path / "hall.json")
    with pytest.raises(InputError, match="cannot read"):
        load_layout(tmp_path / "absent.csv")


def test_bundled_layouts_load():
    for name in ("factory_hall.csv", "factory_cell.csv"):
        layout = load_layout(ROOT / "config" / "worlds" / name)
        assert len(layout.objects) > 20
