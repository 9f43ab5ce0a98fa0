"""`ess evaluate` end to end (§3.6.2): a mission in a small hall whose robot1 and closet2
stand elsewhere than the twin says; the evaluation must find them and only them."""

import csv
import json

import numpy as np
import pytest
from conftest import SMALL_HALL
from ess.cli import main
from ess.config import load_config
from ess.evaluation.evaluate import evaluate_mission
from ess.sim.simulate import simulate
from ess.world.build import build_world

SHIFTS = {"robot1": (0.15, -0.10), "closet2": (0.0, 0.12)}
FAST = {"planner.candidate_step_m": 1.0, "planner.candidate_offset_m": 0.5,
        "robot.inflation_radius_m": 0.4, "tls": "BLK360-0.11", "nbs.candidates": 20,
        "nbs.min_candidates": 5, "nbs.neighbourhood_m": 8.0, "nbs.gain_step_deg": 2.0,
        "nbs.gain_threshold": 50, "planner.sps": 4, "nbs.max_sps": 6}


def _moved_layout() -> str:
    lines = []
    for line in SMALL_HALL.splitlines():
        name = line.split(",")[0]
        if name in SHIFTS:
            f = line.split(",")
            f[1], f[2] = (f"{float(f[1]) + SHIFTS[name][0]:.3f}",
                          f"{float(f[2]) + SHIFTS[name][1]:.3f}")
            line = ",".join(f)
        lines.append(line)
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """(twin, truth, mission) folders: the mission planned on the twin, run in the truth."""
    root = tmp_path_factory.mktemp("evaluate")
    (root / "twin.csv").write_text(SMALL_HALL)
    (root / "truth.csv").write_text(_moved_layout())
    build_world(root / "twin.csv", root / "twin", density=400, seed=0, progress=False)
    build_world(root / "truth.csv", root / "truth", density=400, seed=1, progress=False)
    simulate(root / "truth", root / "m", load_config(overrides=FAST), root / "twin", seed=0,
             progress=False)
    return root / "twin", root / "truth", root / "m"


@pytest.fixture(scope="module")
def evaluated(scene):
    twin, truth, mission = scene
    out = mission / "eval"
    result = evaluate_mission(mission, truth, twin, after=[2], out_dir=out, progress=False)
    rows = {r["name"]: r for r in csv.DictReader(open(out / "objects.csv"))}
    return result, rows, out


def test_shifted_objects_are_found_with_their_shift(evaluated):
    _, rows, _ = evaluated
    for name, (dx, dy) in SHIFTS.items():
        r = rows[name]
        assert r["evaluable"] == "1", name
        assert float(r["dx"]) == pytest.approx(dx, abs=0.01), name
        assert float(r["dy"]) == pytest.approx(dy, abs=0.01), name
        assert (float(r["true_dx"]), float(r["true_dy"])) == pytest.approx((dx, dy), abs=1e-4)
        assert r["shifted"] == "1" and r["shifted_at_0.05"] == "1"


def test_objects_in_place_have_millimetre_errors(evaluated):
    _, rows, _ = evaluated
    still = [r for n, r in rows.items() if n not in SHIFTS and r["evaluable"] == "1"]
    assert still, "no evaluable object in place"
    for r in still:
        assert abs(float(r["dx"])) < 0.01 and abs(float(r["dy"])) < 0.01, r["name"]
        assert r["shifted"] == "0"


def test_confusion_matrix_and_scores(evaluated):
    result, rows, _ = evaluated
    c = result["classification"]["none"]["0.05"]
    evaluable_shifted = sum(rows[n]["evaluable"] == "1" for n in SHIFTS)
    assert (c["tp"], c["fn"], c["fp"]) == (evaluable_shifted, 0, 0)
    assert c["accuracy"] == 1.0 and c["sensitivity"] == 1.0
    assert c["tn"] + c["tp"] + c["not_evaluable"] == len(rows)


def test_density_similarity_and_after_k(evaluated):
    result, rows, out = evaluated
    assert result["density"]["objects"]["p50"] < 0.02  # the objects were scanned densely
    first, last = result["after"]
    assert (first["scans"], last["scans"]) == (2, result["gathered"]["scans"])
    assert (first["similarity_gathered"]["S_M"]
            <= last["similarity_gathered"]["S_M"] + 1e-9)
    assert first["density"]["all"]["p50"] >= last["density"]["all"]["p50"]
    assert {"static", "dynamic", "gathered"} <= set(result["similarity"])
    last_row = result["similarity"]["per_scan"][-1]  # the mission's own score, recomputed
    assert result["similarity"]["static"]["S"] == pytest.approx(last_row["S_static"], abs=1e-9)
    assert last["similarity_gathered"]["S_M"] == pytest.approx(last_row["SM_tls"], abs=1e-9)
    assert result["similarity"]["dynamic"]["S_M"] > 0.2
    for name in ("evaluation.json", "density.png", "pose_errors.png", "pose_scatter.png",
                 "after.png", "localisation.png"):
        assert (out / name).stat().st_size > 0, name
    json.loads((out / "evaluation.json").read_text())  # strict JSON: no NaN
    frac = [float(r["gathered_within_5cm"]) for r in rows.values() if r["gathered_within_5cm"]]
    assert max(frac) > 0.5


def test_the_real_case_a_registered_cloud_against_the_twin(scene, tmp_path, capsys):
    twin, _, mission = scene
    code = main(["evaluate", "--cloud", str(mission / "tls.laz"), "--twin", str(twin),
                 "-o", str(tmp_path / "e")])
    assert code == 0
    result = json.loads((tmp_path / "e" / "evaluation.json").read_text())
    rows = {r["name"]: r for r in csv.DictReader(open(tmp_path / "e" / "objects.csv"))}
    moved = {n for n, r in rows.items() if r["shifted_at_0.05"] == "1"}
    assert moved == {n for n in SHIFTS if rows[n]["evaluable"] == "1"}
    assert result["shifted_at_threshold"]["0.05"] == len(moved)
    assert "true_dx" not in rows["robot1"]  # no truth in the real case
    assert "evaluable" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--after", "99"], "--after"),
    (["--after", "x"], "--after"),
    (["--truth", "/nonexistent"], "not a built world"),
])
def test_bad_input_is_one_line_and_exit_2(scene, tmp_path, capsys, argv, message):
    twin, truth, mission = scene
    args = ["evaluate", str(mission), "-o", str(tmp_path / "e")]
    if "--truth" not in argv:
        args += ["--truth", str(truth)]
    assert main(args + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "e").exists()  # nothing half-written


def test_the_localisation_error_is_the_configured_noise(scene):
    from ess.evaluation.localisation import read_localisation

    loc = read_localisation(scene[2] / "localisation.csv")
    assert len(loc.t) > 5
    assert np.abs(loc.error).max() == 0.0  # FAST has no pose noise


def test_a_corrupt_cloud_is_one_line_and_exit_2(scene, tmp_path, capsys):
    (tmp_path / "scans.e57").write_bytes(b"not an e57 file")
    code = main(["evaluate", "--cloud", str(tmp_path / "scans.e57"), "--twin", str(scene[0]),
                 "-o", str(tmp_path / "e")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "scans.e57" in err[0]
    assert not (tmp_path / "e").exists()
