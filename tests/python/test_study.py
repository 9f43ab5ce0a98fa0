"""`ess study`: spec validation, expansion, resumable runs (local and Dask), tables, plots."""

import csv
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import SMALL_HALL
from ess.errors import InputError
from ess.study.plots import compared_aspects, write_plots
from ess.study.results import ResultTable
from ess.study.runner import run_study
from ess.study.runs import study_runs
from ess.study.spec import load_study
from ess.study.worlds import StudyWorlds

ROOT = Path(__file__).resolve().parents[2]
# One run in a few seconds: 2 scans, coarse scanners and rays, a 2D prior.
TINY = {
    "planner": {"candidate_step_m": 1.0, "candidate_offset_m": 0.5, "dims": 2,
                "angle_step_2d_deg": 2.0, "sps": 1},
    "robot": {"inflation_radius_m": 0.4},
    "tls": {"angular_step_deg": 1.0},
    "lidar": {"h_step_deg": 2.0, "v_step_deg": 2.0},
    "nbs": {"candidates": 20, "min_candidates": 5, "neighbourhood_m": 8.0,
            "gain_step_deg": 2.0, "gain_threshold": 50, "max_sps": 2, "lidar_spacing_m": 4.0},
}


def write_study(folder: Path, name="tiny", **spec) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / "hall.csv").exists():
        (folder / "hall.csv").write_text(SMALL_HALL)
    data = {"name": name, "world": "hall.csv", "density": 50, "config": TINY, **spec}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def error_of(tmp_path, **spec) -> str:
    with pytest.raises(InputError) as err:
        load_study(write_study(tmp_path, **spec))
    return str(err.value)


# --- the spec ------------------------------------------------------------------------------
@pytest.mark.parametrize("spec, field, words", [
    ({"axes": {"planner.spss": [1, 2]}}, "axes.planner.spss", "unknown key"),
    ({"axes": {"planner.dims": [2, 4]}}, "axes.planner.dims", "value 2 (4)"),
    ({"axes": {"disturbance": ["none", "huge"]}}, "axes.disturbance", "small"),
    ({"axes": {"pk": ["no"]}}, "axes.pk", "true or false"),
    ({"axes": {"angular": [0.1, 1.0]}}, "axes.angular", "labelled override sets"),
    ({"axes": {"angular": {"a": {"tls.angular_step_deg": -1}}}},
     "axes.angular.a.tls.h_step_deg", "a number > 0"),
    ({"variants": [{"label": "a", "planner.sps": 2}, {"label": "b", "planner.first": "worst"}]},
     "variants[1].planner.first", "'start', 'best'"),
    ({"variants": [{"planner.sps": 2}]}, "variants[0].label", "label"),
    ({"config": {"nbs": {"max_spz": 3}}, "axes": {"pk": [True]}}, "config.nbs.max_spz",
     "unknown key"),
    ({"axes": {"pk": [True, False]}, "exclude": [{"pks": True}]}, "exclude[0].pks",
     "no such axis"),
    ({"axes": {"pk": [True, False]}, "exclude": [{"pk": "true"}]}, "exclude[0].pk",
     "none of the axis' values"),
    ({"axes": {"pk": [True]}, "seeds": [0, 0]}, "seeds", "different integers"),
    ({"axes": {"pk": [True]}, "world": "nowhere.csv"}, "world", "no such file"),
    ({"axes": {"pk": [True]}, "colour": 1}, "colour", "unknown key"),
    ({"axes": {}}, "axes", "nothing to sweep"),
    # each value loads alone, the combination does not: named with the combination
    ({"variants": [{"label": "rays", "planner.dims": 3, "planner.visibility": "forward"}],
      "axes": {"planner.dims": [3, 2]}}, "planner.visibility",
     "the combination variant=rays, planner.dims=2"),
])
def test_every_bad_value_names_the_file_and_the_key(tmp_path, spec, field, words):
    message = error_of(tmp_path, **spec)
    assert message.startswith(str(tmp_path / "tiny.yaml"))
    assert f"field '{field}'" in message and words in message, message


def test_a_disturbance_needs_a_layout_not_a_built_world(tmp_path, small_world):
    message = error_of(tmp_path, world=str(small_world), axes={"disturbance": ["small"]})
    assert "field 'world'" in message and "layout" in message


def test_expansion_is_the_product_less_the_excluded(tmp_path):
    study = load_study(write_study(
        tmp_path, variants=[{"label": "no prior", "pk": False}, {"label": "8 PK",
                                                                  "planner.sps": 8}],
        axes={"planner.first": ["start", "best"], "tls.height_m": [0.8, 1.0, 1.2],
              "disturbance": ["none", "small"]},
        seeds=[0, 1], exclude=[{"variant": "no prior", "planner.first": "best"},
                               {"tls.height_m": 1.2, "disturbance": "small"}]))
    runs = study_runs(study)
    # 2 × 2 × 3 × 2 = 24 combinations; − 6 (no prior, best) − 4 (1.2 m, small) + 1 (both)
    assert len(runs) == (24 - 6 - 4 + 1) * 2
    assert len({r.id for r in runs}) == len(runs)
    assert [r.id for r in runs] == [r.id for r in study_runs(load_study(study.path))]  # stable
    first = runs[0]
    assert first.label == "no prior | start | height_m=0.8 | none | seed 0"
    assert first.run.pk is False and first.run.disturbance == "none"
    assert first.run.overrides["tls.height_m"] == 0.8
    assert first.run.overrides["planner.seed"] == 0  # the seed seeds the PK plan too
    assert sum(r.run.overrides.get("planner.sps") == 8 for r in runs) == 10 * 2


def test_the_bundled_studies_load_with_the_thesis_run_counts():
    counts = {}
    for name in ("pk_variants", "nbs_split", "robot_sim"):
        study = load_study(ROOT / "config" / "studies" / f"{name}.yaml")
        counts[name] = len(study_runs(study))
        assert study.config["mission.mode"] == ("robot" if name == "robot_sim" else "point")
    assert counts == {"pk_variants": 12 * 3 * 2 * 3 * 3, "nbs_split": 3 * 2 * 3, "robot_sim": 4}
    naex = load_study(ROOT / "config" / "studies" / "naex.yaml")
    assert len(study_runs(naex)) == 2 and naex.config["mission.planner"] == "frontier"
    assert naex.evaluate == ()
    robot_sim = load_study(ROOT / "config" / "studies" / "robot_sim.yaml")
    assert robot_sim.evaluate == (6, 10, 25, 30, 35)
    for name in ("pk_variants", "nbs_split", "robot_sim", "naex"):  # chapter 4 has no fences
        assert load_study(ROOT / "config" / "studies" / f"{name}.yaml").world.name == \
            "factory_hall_open.csv"


def test_disturbed_worlds_are_built_once_and_the_prior_stays_undisturbed(tmp_path):
    study = load_study(write_study(tmp_path, axes={"disturbance": ["none", "small", "thesis9"]}))
    worlds = StudyWorlds(study, tmp_path / "out")
    worlds.prepare({("small", 0), ("thesis9", 0), ("none", 3)}, progress=False)
    base = worlds.truth("none", 3)
    assert worlds.prior("small") == base and worlds.prior("none") is None
    shifted = {}
    for version in ("small", "thesis9"):
        rows = read_csv(worlds.truth(version, 0) / "objects.csv")
        shifted[version] = sum(r["shifted"].lower() in ("1", "true") for r in rows)
    # 4 movable objects (the fence stays): small shifts round(4 / 3) = 1, thesis9 all 4
    assert shifted == {"small": 1, "thesis9": 4}
    assert len(list((tmp_path / "out" / "worlds").iterdir())) == 3
    mtime = (base / "truth.npz").stat().st_mtime_ns
    worlds.prepare({("small", 0)}, progress=False)  # nothing to build again
    assert (base / "truth.npz").stat().st_mtime_ns == mtime


# --- running -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A 2 × 1 × 2-seed study run on two local workers."""
    folder = tmp_path_factory.mktemp("study")
    study = load_study(write_study(folder, axes={"tls.height_m": [0.8, 1.0],
                                                 "planner.first": ["start"]}, seeds=[0, 1]))
    summary = run_study(study, folder / "out", workers=2, progress=False)
    return study, folder / "out", summary


def test_a_study_writes_runs_tables_and_plots(finished):
    study, out, summary = finished
    assert (summary.total, summary.skipped, summary.ran, summary.failed) == (4, 0, 4, [])
    rows = read_csv(out / "results.csv")
    assert len(rows) == 4
    assert list(rows[0])[:7] == ["id", "label", "tls.height_m", "planner.first",
                                 "pk_sps_total", "seed", "scans"]
    assert {(r["tls.height_m"], r["seed"]) for r in rows} == {("0.8", "0"), ("0.8", "1"),
                                                              ("1.0", "0"), ("1.0", "1")}
    curves = read_csv(out / "curves.csv")
    for row in rows:
        assert row["scans"] == "2" and row["pk_sps_total"] == "1"
        assert 0 < float(row["SM_tls"]) <= 1 and float(row["wall_s"]) > 0
        assert row["stop_reason"]
        done = json.loads((out / "runs" / row["id"] / "done.json").read_text())
        assert done["stop_reason"] == row["stop_reason"]
        assert done["overrides"]["tls.height_m"] == float(row["tls.height_m"])
        mine = [c for c in curves if c["id"] == row["id"]]
        assert [c["scan"] for c in mine] == ["1", "2"]
        assert float(mine[-1]["SM_tls"]) == pytest.approx(float(row["SM_tls"]), abs=1e-12)
        assert float(mine[0]["SM_tls"]) <= float(mine[1]["SM_tls"]) + 1e-9
    for name in ("curves.png", "by_tls.height_m.png"):
        assert (out / name).stat().st_size > 10_000, name
    assert not (out / "compare.png").exists()  # one algorithm variant: nothing to compare


def test_a_killed_study_resumes_with_only_the_missing_runs(finished, tmp_path):
    study, done_out, _ = finished
    out = tmp_path / "out"
    shutil.copytree(done_out, out)
    runs = sorted((out / "runs").iterdir())
    killed = runs[1]
    (killed / "done.json").unlink()  # killed before it finished: a half folder stays
    (killed / "mission" / "half-written.tmp").write_text("x")
    before = {r.name: (r / "done.json").stat().st_mtime_ns for r in runs if r != killed}
    summary = run_study(study, out, progress=False)
    assert (summary.skipped, summary.ran, summary.failed) == (3, 1, [])
    assert not (killed / "mission" / "half-written.tmp").exists()  # started afresh
    assert (killed / "done.json").is_file()
    assert before == {r.name: (r / "done.json").stat().st_mtime_ns for r in runs
                      if r != killed}
    rows = read_csv(out / "results.csv")
    old = {r["id"]: r for r in read_csv(done_out / "results.csv")}
    assert len(rows) == 4
    for row in rows:  # the same seed gives the same mission
        assert row["SM_tls"] == old[row["id"]]["SM_tls"] and row["scans"] == "2"


@pytest.fixture(scope="module")
def failing(tmp_path_factory):
    """2 runs, one of which cannot plan (the inflated robot fills the whole hall)."""
    folder = tmp_path_factory.mktemp("failing")
    return load_study(write_study(folder, name="failing",
                                  axes={"robot.inflation_radius_m": [0.4, 6.0]}))


def _without_wall(path: Path) -> list[dict]:
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in read_csv(path)]


@pytest.fixture(scope="module")
def failing_local(failing, tmp_path_factory):
    out = tmp_path_factory.mktemp("failing_local") / "out"
    return out, run_study(failing, out, progress=False)


def test_a_failed_run_is_recorded_and_the_rest_finish(failing_local):
    out, summary = failing_local
    assert summary.ran == 2 and len(summary.failed) == 1
    run_id, label, message = summary.failed[0]
    assert "inflation_radius_m=6" in label and "obstacle" in message
    failed = json.loads((out / "runs" / run_id / "failed.json").read_text())
    assert "obstacle" in failed["message"] and "Traceback" in failed["traceback"]
    assert not (out / "runs" / run_id / "done.json").exists()
    rows = read_csv(out / "results.csv")
    assert len(rows) == 1 and rows[0]["robot.inflation_radius_m"] == "0.4"


def test_the_dask_path_gives_the_same_results(failing, failing_local, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    out = tmp_path / "out"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        summary = run_study(failing, out, scheduler=cluster.scheduler_address, progress=False)
    assert summary.ran == 2 and len(summary.failed) == 1
    assert _without_wall(out / "results.csv") == _without_wall(failing_local[0] /
                                                                "results.csv")
    assert (out / "curves.csv").read_text() == (failing_local[0] / "curves.csv").read_text()


def test_cli_exit_2_when_a_run_failed(failing, failing_local, capsys):
    from ess.cli import main

    out, _ = failing_local
    assert main(["study", str(failing.path), "-o", str(out)]) == 2  # the failed one re-runs
    captured = capsys.readouterr()
    assert "2 runs, 1 finished before, 1 run now, 1 failed" in captured.out
    assert captured.err.strip().endswith("1 of 2 runs failed (see "
                                         f"{out}/runs/<id>/failed.json)")


def test_cli_bad_yaml_exit_2_one_line_no_traceback(tmp_path):
    path = write_study(tmp_path, axes={"planner.dims": [2, 5]})
    r = subprocess.run([sys.executable, "-m", "ess.cli", "study", str(path), "-o",
                        str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert "axes.planner.dims" in r.stderr and str(path) in r.stderr
    assert not (tmp_path / "out").exists()  # nothing ran
    (tmp_path / "broken.yaml").write_text("name: [unclosed\n")
    r = subprocess.run([sys.executable, "-m", "ess.cli", "study", str(tmp_path / "broken.yaml"),
                        "-o", str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "not a readable study file" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


# --- plots from a table (Fig. 4.11, 4.12) ---------------------------------------------------
def _table() -> ResultTable:
    """Table 4.5-like variants (first SP, dims, parts with SPs per part) × heights × seeds."""
    rows = []
    variants = [("whole fixed", 8, 1, "start"), ("parts fixed", 1, 8, "start"),
                ("parts best", 1, 8, "best")]
    for label, sps, parts, first in variants:
        for dims in (2, 3):
            for height in (0.8, 1.0):
                for seed in (0, 1, 2):
                    score = 0.5 + 0.1 * (dims == 3) - 0.05 * (first == "best") + 0.01 * seed
                    rows.append({"id": f"{label}{dims}{height}{seed}",
                                 "variant": f"{label} {dims}D", "tls.height_m": height,
                                 "planner.sps": sps,
                                 "planner.parts": parts, "planner.first": first,
                                 "planner.dims": dims, "pk_sps_total": sps * parts, "seed": seed,
                                 "SM_tls": score})
    return ResultTable(rows, ["variant", "tls.height_m", "planner.sps", "planner.parts",
                              "planner.first", "planner.dims"],
                       {"variant", "planner.sps", "planner.parts", "planner.first",
                        "planner.dims"}, {"planner.sps", "planner.parts", "planner.first",
                                          "planner.dims"})


def test_strategies_are_compared_among_variants_that_differ_only_in_them():
    aspects = dict(compared_aspects(_table()))
    assert set(aspects) == {"planner.parts", "planner.first", "planner.dims"}
    # the division is compared at the same total of PK SPs (1 × 8 parts = 8 whole)
    assert "pk_sps_total" in aspects["planner.parts"]
    assert "planner.sps" not in aspects["planner.parts"] and "variant" not in \
        aspects["planner.parts"]


def test_plots_follow_the_factors(tmp_path):
    class Named:
        name = "fake"

    table = _table()
    table.curves = {}
    written = write_plots(Named(), table, tmp_path)
    assert sorted(p.name for p in written) == ["by_tls.height_m.png", "compare.png",
                                               "curves.png"]
    assert all(p.stat().st_size > 10_000 for p in written)
    assert not math.isnan(sum(r["SM_tls"] for r in table.rows))


def test_a_study_that_evaluates_writes_evaluation_csv(tmp_path):
    """evaluate: {after: [1]}: each mission scored (Table 4.7's rows) into evaluation.csv."""
    spec = {"axes": {"disturbance": ["thesis9"]}, "evaluate": {"after": [1]},
            "density": 200, "config": {**TINY, "nbs": {**TINY["nbs"], "max_sps": 3}}}
    summary = run_study(load_study(write_study(tmp_path, **spec)), tmp_path / "out",
                        progress=False)
    assert not summary.failed
    rows = read_csv(tmp_path / "out" / "evaluation.csv")
    run = next((tmp_path / "out" / "runs").iterdir())
    result = json.loads((run / "mission" / "evaluation" / "evaluation.json").read_text())
    assert result["twin"] != result["truth"]  # checked against the undisturbed prior
    assert {r["scans"] for r in rows} == {"1", str(result["gathered"]["scans"])}
    assert {r["border_m"] for r in rows} == {"none", "0.01", "0.02", "0.05"}
    last = [r for r in rows if r["scans"] == str(result["gathered"]["scans"])
            and r["border_m"] == "none" and r["threshold_m"] == "0.05"]
    c = result["classification"]["none"]["0.05"]
    assert [(int(r["tn"]), int(r["tp"])) for r in last] == [(c["tn"], c["tp"])]
    accuracy = tmp_path / "out" / "accuracy.png"  # Table 4.2 / Fig. 4.24's figure
    assert accuracy in summary.outputs and accuracy.stat().st_size > 10_000
