"""The world commands as a user meets them: files written, bad input as one line + status 2."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ess.world.layout import load_layout

ROOT = Path(__file__).resolve().parents[2]
AWS = ROOT.parent / "shared" / "data" / "real" / "aws_small_warehouse" / "worlds"

GOOD = """# hall: 6.0 5.0 3.0
# resolution: 0.1
# start: 1.0 1.0
# shell: true
name,x,y,z,roll,pitch,yaw,template
robot1,3.0,2.5,0.0,0,0,90,manipulator_a
closet1,5.0,4.0,0.0,0,0,0,closet_a
"""


def ess(*args):
    return subprocess.run([sys.executable, "-m", "ess.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


def assert_clean_error(result, *words):
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    for word in words:
        assert word in lines[0]


def test_build_writes_the_world_folder(tmp_path):
    layout = tmp_path / "cell.csv"
    layout.write_text(GOOD)
    r = ess("world", "build", layout, "-o", tmp_path / "w", "--density", 200)
    assert r.returncode == 0, r.stderr
    for name in ("scene.obj", "reference.ply", "model.bt", "reference_index.npz", "truth.npz",
                 "objects.csv", "world.sdf", "topview.png"):
        assert (tmp_path / "w" / name).stat().st_size > 0, name
    assert "2 objects" in r.stdout
    info = ess("map", "info", tmp_path / "w" / "model.bt")
    assert info.returncode == 0 and "resolution 0.1 m" in info.stdout


@pytest.mark.parametrize("row, words", [
    ("robot2,1.0,2.0,0,0,0,manipulator_a", ["row 8", "column"]),
    ("robot2,1.0,two,0,0,0,0,manipulator_a", ["row 8", "'y'"]),
    ("robot2,1.0,2.0,0,0,0,0,teapot", ["row 8", "teapot"]),
])
def test_malformed_rows_leave_no_output(tmp_path, row, words):
    layout = tmp_path / "bad.csv"
    layout.write_text(GOOD + row + "\n")
    out = tmp_path / "w"
    r = ess("world", "build", layout, "-o", out)
    assert_clean_error(r, "bad.csv", *words)
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["bad.csv"]  # no temporary folder left


def test_failed_rebuild_keeps_the_previous_folder(tmp_path):
    layout = tmp_path / "cell.csv"
    layout.write_text(GOOD)
    out = tmp_path / "w"
    assert ess("world", "build", layout, "-o", out, "--density", 100).returncode == 0
    before = (out / "model.bt").read_bytes()
    layout.write_text(GOOD + "broken,row\n")
    assert_clean_error(ess("world", "build", layout, "-o", out), "cell.csv")
    assert (out / "model.bt").read_bytes() == before


def test_disturb_records_true_shifts(tmp_path):
    out = tmp_path / "moved.csv"
    r = ess("world", "disturb", ROOT / "config" / "worlds" / "factory_hall.csv", "-o", out,
            "--ratio", "0.3333", "--sigma", "0.25", "--seed", "4",
            "--shift", "cell1_robot1:0.15:-0.1")
    assert r.returncode == 0, r.stderr
    moved = load_layout(out)
    original = load_layout(ROOT / "config" / "worlds" / "factory_hall.csv")
    shifted = {p.name: p for p in moved.objects if p.shift is not None}
    assert len(shifted) > 30
    explicit = shifted["cell1_robot1"]
    assert explicit.shift[0] == pytest.approx(0.15) and explicit.shift[1] == pytest.approx(-0.1)
    for p in moved.objects:
        q = original.get(p.name)
        if p.shift is None:
            assert (p.x, p.y) == (q.x, q.y)
        else:
            np.testing.assert_allclose([p.x - q.x, p.y - q.y], p.shift[:2], atol=1e-6)


def test_disturb_rejects_unknown_object(tmp_path):
    r = ess("world", "disturb", ROOT / "config" / "worlds" / "factory_hall.csv", "-o",
            tmp_path / "m.csv", "--shift", "nosuchthing:0.1:0.1")
    assert_clean_error(r, "nosuchthing")
    assert not (tmp_path / "m.csv").exists()


def test_import_sdf_rejects_a_file_that_is_not_sdf(tmp_path):
    bogus = tmp_path / "notes.world"
    bogus.write_text("this is not xml")
    r = ess("world", "import-sdf", bogus, "-o", tmp_path / "out")
    assert_clean_error(r, "notes.world")
    assert not (tmp_path / "out").exists()


def test_import_sdf_builds_the_real_warehouse(tmp_path):
    world = AWS / "no_roof_small_warehouse.world"
    if not world.is_file():
        pytest.skip(f"real data absent: {world}")
    r = ess("world", "import-sdf", world, "-o", tmp_path / "aws", "--density", 50)
    assert r.returncode == 0, r.stderr
    assert "25 objects" in r.stdout
    truth = np.load(tmp_path / "aws" / "world" / "truth.npz")
    assert truth["n_free"] > 5 * truth["n_occupied"] > 0
    # import-sdf builds through build_world: the simulator's index of the reference is there
    from ess.sim.reference_index import load_reference_index

    assert load_reference_index(tmp_path / "aws" / "world", 0.1) is not None
