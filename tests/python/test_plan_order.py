"""planner.order (§3.3.5): the thesis' greedy nearest-neighbour SP order beside the improved one."""

import numpy as np
import pytest
import yaml
from ess.cli import main
from ess.config import load_config
from ess.planning.ordering import greedy_path, order_positions, path_length
from ess.planning.pk import run_pk
from ess.planning.prior import load_prior
from ess.planning.report import read_plan, summary_table, write_plan

# 10 SPs of a 2D plan (fast) in the small hall, seed 0: there the greedy order is ~25 % longer
SMALL = {"planner.candidate_step_m": 1.0, "planner.candidate_offset_m": 0.5, "planner.sps": 10,
         "planner.min_gain": 0, "planner.dims": 2, "planner.seed": 0,
         "robot.inflation_radius_m": 0.4}


def _plan(world, order):
    config = load_config(overrides={**SMALL, "planner.order": order})
    prior = load_prior(world, z_band=tuple(config.planner.z_band))
    return run_pk(prior, config, prior.start_xy, progress=False), config


@pytest.fixture(scope="module")
def plans(small_world):
    return {order: _plan(small_world, order) for order in ("improved", "greedy")}


def _xy(plan):
    return [(sp.x, sp.y) for sp in plan.scanning_positions]


def test_greedy_plan_drives_the_greedy_functions_order(plans):
    (greedy, config), (improved, _) = plans["greedy"], plans["improved"]
    g, i = greedy.plan, improved.plan
    assert sorted(_xy(g)) == sorted(_xy(i))  # the same SPs, only their order differs
    # Dijkstra distances between the SPs on the inflated grid, as the planner measures them
    inflated = greedy.grid.inflate(config.robot.inflation_m)
    nodes = inflated.world_to_cell(np.array(sorted(_xy(g)[1:])))  # SP 0 is at the start
    nodes = np.vstack([inflated.world_to_cell(np.array(_xy(g)[:1])), nodes])
    dist = inflated.pairwise_distances(nodes) * inflated.resolution
    expect = greedy_path(dist, 0)
    cells = [tuple(c) for c in inflated.world_to_cell(np.array(_xy(g)))]
    assert cells == [tuple(nodes[k]) for k in expect]
    assert g.path_length_m == pytest.approx(path_length(dist, expect), abs=1e-6)
    assert g.greedy_path_length_m == pytest.approx(g.path_length_m, abs=1e-9)
    # both costs are reported either way, and the improved one is never longer
    assert i.path_length_m < g.path_length_m - 1.0  # here the option changes the route
    assert _xy(i) != _xy(g)
    assert g.improved_path_length_m == pytest.approx(i.path_length_m, abs=1e-9)
    assert i.greedy_path_length_m == pytest.approx(g.greedy_path_length_m, abs=1e-9)
    tls, robot = config.tls, config.robot
    assert g.estimated_mission_time_s == pytest.approx(
        len(g.scanning_positions) * tls.scan_duration_s + g.path_length_m / robot.speed_m_s)
    for sp in g.scanning_positions:  # the driven path is the greedy one, through every SP
        assert np.min(np.linalg.norm(g.path_xy - [sp.x, sp.y], axis=1)) < 0.08


def test_plan_yaml_records_the_order(plans, tmp_path):
    for order, (result, _) in plans.items():
        write_plan(result.plan, tmp_path / order)
        doc = yaml.safe_load((tmp_path / order / "plan.yaml").read_text())
        assert doc["order"] == order and doc["parameters"]["config"]["planner"]["order"] == order
        back = read_plan(tmp_path / order / "plan.yaml")
        assert back.order == order
        assert back.improved_path_length_m == pytest.approx(result.plan.improved_path_length_m,
                                                            abs=1e-3)
    text = summary_table(plans["greedy"][0].plan)
    assert "the thesis' greedy order" in text and "improved order" in text
    doc = yaml.safe_load((tmp_path / "greedy" / "plan.yaml").read_text())
    doc.pop("order"), doc.pop("improved_path_length_m")  # a plan from before planner.order
    (tmp_path / "old.yaml").write_text(yaml.safe_dump(doc))
    old = read_plan(tmp_path / "old.yaml")
    assert old.order == "improved" and old.improved_path_length_m is None
    doc["order"] = "random"
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(Exception, match="field 'order'"):
        read_plan(tmp_path / "bad.yaml")


def test_order_positions_greedy_choice():
    rng = np.random.default_rng(4)
    for n in (6, 14):  # exact and heuristic improvement
        p = rng.random((n, 2)) * 30.0
        dist = np.linalg.norm(p[:, None] - p[None], axis=-1)
        both = order_positions(dist, 0), order_positions(dist, 0, use="greedy")
        assert both[1].order == greedy_path(dist, 0) and both[1].used == "greedy"
        assert both[1].length == pytest.approx(path_length(dist, both[1].order))
        assert both[0].length <= both[1].length
        assert both[1].improved_length == both[0].length == both[0].improved_length
    with pytest.raises(ValueError, match="use"):
        order_positions(dist, 0, use="shortest")


def test_cli_order_flag(small_world, tmp_path, capsys):
    cfg = tmp_path / "small.yaml"
    cfg.write_text(yaml.safe_dump({"planner": {"candidate_step_m": 1.0, "sps": 4, "dims": 2,
                                               "candidate_offset_m": 0.5},
                                   "robot": {"inflation_radius_m": 0.4}}))
    assert main(["plan", str(small_world), "-o", str(tmp_path / "p"), "--config", str(cfg),
                 "--order", "greedy"]) == 0
    assert "the thesis' greedy order" in capsys.readouterr().out
    assert yaml.safe_load((tmp_path / "p" / "plan.yaml").read_text())["order"] == "greedy"
