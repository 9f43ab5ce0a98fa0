"""One run of a study, as a worker process (local pool or Dask) executes it.

A Job holds only plain values (paths as text, dicts), so it pickles for any executor, and
the worker loads the config itself. Exceptions are caught here and written to failed.json,
so a bad run costs itself only; done.json is written last, after the mission folder is whole.
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from ess.study.runs import DONE, FAILED, MISSION, write_json


@dataclass(frozen=True)
class Job:
    folder: str  # DIR/runs/<id>
    truth: str  # world folder of the hall as it is
    prior: str | None  # the PK phase's prior (None: the truth)
    overrides: dict
    seed: int
    use_pk: bool
    record: dict  # id, label, values, ... (copied into done.json / failed.json)
    evaluate: tuple[int, ...] | None = None  # `ess evaluate` afterwards, after these k too


def _evaluate(job: Job, mission: Path, config) -> None:
    """mission/evaluation: the gathered data scored against the truth, the prior as the twin
    (the objects are checked where the plan said they stand), after each k the mission got
    to (a mission that stopped early has fewer scans)."""
    from ess.evaluation.evaluate import evaluate_mission
    from ess.evaluation.gathered import load_gathered

    scans = load_gathered(mission).scans
    after = [k for k in job.evaluate if k < scans] or None
    evaluate_mission(mission, Path(job.truth), Path(job.prior or job.truth), after,
                     mission / "evaluation", config, progress=False)


def execute_run(job: Job) -> dict:
    """Runs the mission of `job`; returns {'id', 'ok', 'message'} (never raises for a failure
    of the run itself, only for Ctrl-C)."""
    from ess.config import load_config
    from ess.sim.simulate import simulate

    folder = Path(job.folder)
    start = time.perf_counter()
    try:
        config = load_config(overrides=job.overrides)
        # The frontier baseline has no prior; the undisturbed world is still the twin that
        # its objects are checked against.
        prior = Path(job.prior) if job.prior and config.mission.planner == "ess" else None
        reason = simulate(Path(job.truth), folder / MISSION, config, prior, job.seed,
                          use_pk=job.use_pk, progress=False)
        if job.evaluate is not None:
            _evaluate(job, folder / MISSION, config)
    except Exception as err:  # the study goes on; the record says what went wrong
        message = f"{type(err).__name__}: {err}"
        write_json(folder / FAILED, {**job.record, "message": message,
                                     "traceback": traceback.format_exc(),
                                     "wall_s": time.perf_counter() - start})
        return {"id": job.record["id"], "ok": False, "message": message}
    write_json(folder / DONE, {**job.record, "stop_reason": reason,
                               "wall_s": time.perf_counter() - start})
    return {"id": job.record["id"], "ok": True, "message": reason}
