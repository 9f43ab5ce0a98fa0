"""Shared fixtures: where the real data beside the checkout live."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
REAL = ROOT.parent / "shared" / "data" / "real"


@pytest.fixture
def real_map():
    """Path of a real OctoMap file, or a skip naming what is absent."""

    def get(name: str) -> Path:
        path = REAL / "octomap" / name
        if not path.is_file():
            pytest.skip(f"real data absent: {path}")
        return path

    return get


# A small hall with a fence between two robot cells: for planning and mission tests.
SMALL_HALL = """# hall: 16 10 4
# resolution: 0.1
# start: 1.5 1.5
name,x,y,z,roll,pitch,yaw,template
robot1,5.0,5.0,0,0,0,0,manipulator_a
robot2,11.0,5.0,0,0,0,180,manipulator_b
closet1,8.0,1.0,0,0,0,0,closet_a
closet2,8.0,9.0,0,0,0,0,closet_b
wall1,8.0,5.0,0,0,0,90,fence_c
"""


@pytest.fixture(scope="session")
def small_world(tmp_path_factory):
    """SMALL_HALL built once per test session (world folder path)."""
    from ess.world.build import build_world

    folder = tmp_path_factory.mktemp("small_world")
    (folder / "hall.csv").write_text(SMALL_HALL)
    build_world(folder / "hall.csv", folder / "world", density=50, progress=False)
    return folder / "world"


@pytest.fixture
def no_mission_figures(monkeypatch):
    """The mission's PNGs take a third of a small mission's time; tested elsewhere."""
    import ess.sim.mission

    monkeypatch.setattr(ess.sim.mission, "plot_mission", lambda *a, **k: None)
    monkeypatch.setattr(ess.sim.mission, "plot_coverage", lambda *a, **k: None)
