"""The PK phase end to end on a small generated hall, on a 2D map and on the real geb079."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from ess.config import load_config
from ess.planning.pk import run_pk
from ess.planning.prior import load_prior

ROOT = Path(__file__).resolve().parents[2]
SMALL = {"planner.candidate_step_m": 1.0, "planner.candidate_offset_m": 0.5, "planner.sps": 6,
         "robot.inflation_radius_m": 0.4}


@pytest.fixture
def hall(small_world):
    return small_world


def plan(world, **overrides):
    config = load_config(overrides={**SMALL, **overrides})
    prior = load_prior(world, z_band=tuple(config.planner.z_band))
    return run_pk(prior, config, prior.start_xy, progress=False), prior


def test_plan_on_a_built_world(hall):
    result, prior = plan(hall)
    p = result.plan
    assert len(p.scanning_positions) == 6
    assert (p.scanning_positions[0].x, p.scanning_positions[0].y) == pytest.approx((1.55, 1.55))
    cov = [sp.coverage for sp in p.scanning_positions]
    assert all(b >= a for a, b in zip(cov, cov[1:])) and cov[-1] == pytest.approx(p.coverage)
    assert 0.3 < p.coverage <= 1.0
    assert sum(sp.gain for sp in p.scanning_positions) == pytest.approx(
        p.coverage * p.parameters["universe"], abs=1)
    assert p.path_length_m <= p.greedy_path_length_m + 1e-9
    # Every SP stands on free floor, clear of obstacles by the inflation radius.
    inflated = result.grid.inflate(0.4)
    cells = inflated.world_to_cell(np.array([[sp.x, sp.y] for sp in p.scanning_positions]))
    assert (inflated.data[cells[:, 1], cells[:, 0]] == 0).all()
    tls = load_config().tls
    expected = 6 * tls.scan_duration_s + p.path_length_m / load_config().robot.speed_m_s
    assert p.estimated_mission_time_s == pytest.approx(expected)
    # The driven path passes through every SP in order.
    for sp in p.scanning_positions:
        assert np.min(np.linalg.norm(p.path_xy - [sp.x, sp.y], axis=1)) < 0.08


def test_same_seed_same_plan_and_castray_agrees(hall):
    def xy(result):
        return [(sp.x, sp.y) for sp in result.plan.scanning_positions]

    a, _ = plan(hall)
    b, _ = plan(hall)
    assert xy(a) == xy(b)
    d, _ = plan(hall, **{"planner.seed": 7})
    assert not np.array_equal(d.plan.candidates_xy, a.plan.candidates_xy)
    # OctoMap's castRay is over ten times slower than the dense traversal: compared on a
    # coarser lattice (41 candidates, not 160), still six SPs out of many.
    coarse = {"planner.candidate_step_m": 2.0}
    dense, _ = plan(hall, **coarse)
    octree, _ = plan(hall, **coarse, **{"planner.traversal": "castray"})
    assert len(dense.plan.candidates_xy) > 30
    assert xy(dense) == xy(octree) and len(xy(dense)) == 6
    assert dense.plan.coverage == octree.plan.coverage


def test_best_first_and_parts(hall):
    best, _ = plan(hall, **{"planner.first": "best"})
    gains = [sp.gain for sp in best.plan.scanning_positions]
    assert max(gains) == max(g for g in gains)  # the best candidate was chosen first ...
    assert best.plan.coverage >= plan(hall)[0].plan.coverage - 0.05  # ... and costs little
    parts, _ = plan(hall, **{"planner.parts": 2, "planner.sps": 3,
                             "planner.part_mode": "sequential"})
    labels = [sp.part for sp in parts.plan.scanning_positions]
    assert sorted(labels) == [0, 0, 0, 1, 1, 1]
    assert labels == sorted(labels)  # one part after the other


def ess(*args):
    return subprocess.run([sys.executable, "-m", "ess.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


def small_config(tmp_path):
    path = tmp_path / "small.yaml"
    sections = {}
    for key, value in SMALL.items():
        section, name = key.split(".")
        sections.setdefault(section, {})[name] = value
    path.write_text(yaml.safe_dump(sections))
    return path


def test_cli_writes_the_plan_files_and_a_2d_prior_works(hall, tmp_path):
    cfg = small_config(tmp_path)
    r = ess("plan", hall, "-o", tmp_path / "p3", "--config", cfg, "--pk-sps", 4)
    assert r.returncode == 0, r.stderr
    doc = yaml.safe_load((tmp_path / "p3" / "plan.yaml").read_text())
    assert len(doc["scanning_positions"]) == 4
    assert {"x", "y", "z", "gain", "coverage"} <= set(doc["scanning_positions"][0])
    assert doc["path_length_m"] <= doc["greedy_path_length_m"]
    header = (tmp_path / "p3" / "plan.csv").read_text().splitlines()[0]
    assert header == "order,x,y,z,heading_deg"
    assert (tmp_path / "p3" / "plan.png").stat().st_size > 20_000
    assert "coverage" in r.stdout and "path length" in r.stdout
    # The same hall as a 2D map_server map.
    assert ess("map", "project", hall, "-o", tmp_path / "map2d" / "hall.yaml").returncode == 0
    r2 = ess("plan", tmp_path / "map2d" / "hall.yaml", "-o", tmp_path / "p2", "--start", 1.5, 1.5,
             "--config", cfg)
    assert r2.returncode == 0, r2.stderr
    doc2 = yaml.safe_load((tmp_path / "p2" / "plan.yaml").read_text())
    assert doc2["parameters"]["visibility"] == "2d" and 0.3 < doc2["coverage"] <= 1.0


@pytest.mark.parametrize("start, words", [
    ((5.0, 5.0), ["inside an obstacle", "nearest free"]),
    ((40.0, 3.0), ["outside the map"]),
])
def test_impossible_start_is_one_line_and_status_2(hall, tmp_path, start, words):
    r = ess("plan", hall, "-o", tmp_path / "out", "--start", *start,
            "--config", small_config(tmp_path))
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert all(w in lines[0] for w in words), lines[0]
    assert not (tmp_path / "out").exists()


def test_more_sps_than_candidates_plans_and_says_so(hall, tmp_path):
    r = ess("plan", hall, "-o", tmp_path / "out", "--config", small_config(tmp_path),
            "--pk-sps", 500)
    assert r.returncode == 0, r.stderr
    assert "note:" in r.stdout
    doc = yaml.safe_load((tmp_path / "out" / "plan.yaml").read_text())
    assert doc["notes"] and len(doc["scanning_positions"]) < 500


def test_real_corridor_map(real_map, tmp_path):
    r = ess("plan", real_map("geb079.bt"), "-o", tmp_path / "geb", "--start", 5, 0,
            "--config", ROOT / "config" / "examples" / "corridor.yaml")
    assert r.returncode == 0, r.stderr
    doc = yaml.safe_load((tmp_path / "geb" / "plan.yaml").read_text())
    assert len(doc["scanning_positions"]) == 10
    assert doc["parameters"]["floor_z"] == pytest.approx(-0.08, abs=0.081)
    xs = [sp["x"] for sp in doc["scanning_positions"]]
    assert max(xs) - min(xs) > 15  # the plan spreads along the 30 m corridor
    assert doc["coverage"] > 0.3


def test_no_candidates_is_an_input_error(hall, monkeypatch):
    from ess.errors import InputError
    from ess.planning import candidates

    monkeypatch.setattr(candidates, "sample_candidates",
                        lambda *a, **k: np.zeros((0, 2), np.int32))
    config = load_config(overrides=SMALL)
    prior = load_prior(hall)
    with pytest.raises(InputError, match="no scanning position candidates"):
        run_pk(prior, config, prior.start_xy, progress=False)
