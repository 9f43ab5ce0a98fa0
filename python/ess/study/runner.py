"""`ess study`: every run of a study, resumable, on local processes or a Dask cluster.

Finished runs (done.json) are skipped, so a killed study resumes where it was; a run folder
without done.json is removed and run again. Worlds are built first, in this process (see
worlds.py). Then the runs go to N local worker processes (a run itself uses both cores, so
one worker is the default) or, given a scheduler address, to a Dask cluster. At the end the
tables and plots are written again from every finished run folder.
"""

from __future__ import annotations

import logging
import multiprocessing
import shutil
import signal
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures import as_completed as local_completed
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from ess.fileio import atomic_path
from ess.study.runs import DONE, FAILED, StudyRun, study_runs, write_json
from ess.study.spec import Study
from ess.study.worker import Job, execute_run
from ess.study.worlds import StudyWorlds

log = logging.getLogger(__name__)


@dataclass
class StudySummary:
    total: int
    skipped: int  # finished before this call
    ran: int = 0
    failed: list[tuple[str, str, str]] = field(default_factory=list)  # (id, label, message)
    outputs: list[Path] = field(default_factory=list)  # tables and plots written


def _job(r: StudyRun, out_dir: Path, worlds: StudyWorlds, evaluate) -> Job:
    prior = worlds.prior(r.run.disturbance)
    return Job(str(r.folder(out_dir)), str(worlds.truth(r.run.disturbance, r.run.seed)),
               str(prior) if prior else None, r.run.overrides, r.run.seed, r.run.pk,
               r.record(), evaluate)


def _ignore_sigint() -> None:
    """Worker start-up: Ctrl-C reaches the whole process group; the parent alone handles it
    (a worker would otherwise report its run as failed and start the next queued one)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Cancels what is queued and ends the running runs now (their folders have no
    done.json, so the next `ess study` runs them again)."""
    if hasattr(pool, "terminate_workers"):  # Python 3.14+
        pool.terminate_workers()
        return
    # No public way before 3.14; shutdown forgets the processes, so take them first.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()


def _local(jobs: list[Job], workers: int):
    """The result dict of each run as it ends, on `workers` fresh processes."""
    # spawn, not fork: the parent may hold OpenMP threads (world builds), which fork breaks.
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context,
                               initializer=_ignore_sigint)
    try:
        futures = {pool.submit(execute_run, job): job for job in jobs}
        for fut in local_completed(futures):
            yield _result(fut, futures[fut])
    except BaseException:  # Ctrl-C (or an error here): do not wait for the queued runs
        _stop_workers(pool)
        raise
    finally:
        pool.shutdown(wait=True)


def _dask(jobs: list[Job], address: str):
    """The result dict of each run as it ends, on the Dask cluster at `address`."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        from ess.errors import InputError

        raise InputError("--scheduler needs Dask: pip install 'ess[study]'",
                         field="--scheduler") from None
    with Client(address) as client:
        futures = {client.submit(execute_run, job, key=f"ess-run-{job.record['id']}",
                                 pure=False): job for job in jobs}
        try:
            for fut in as_completed(list(futures)):
                yield _result(fut, futures[fut])
        except BaseException:
            client.cancel(list(futures))
            raise


def _result(fut, job: Job) -> dict:
    """The worker's answer; a worker that died (not the run raising) is recorded here."""
    try:
        return fut.result()
    except Exception as err:
        message = f"worker lost: {type(err).__name__}: {err}"
        write_json(Path(job.folder) / FAILED, {**job.record, "message": message})
        return {"id": job.record["id"], "ok": False, "message": message}


def run_study(study: Study, out_dir: str | Path, workers: int = 1, scheduler: str | None = None,
              progress: bool = True) -> StudySummary:
    """Runs every unfinished run of `study` into out_dir, then writes results.csv,
    curves.csv and the plots from all finished runs. Failed runs are in the summary."""
    from ess.study.plots import write_plots
    from ess.study.results import write_tables

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(out_dir / "study.yaml") as tmp:  # the spec this folder was run with
        shutil.copyfile(study.path, tmp)
    runs = study_runs(study)
    pending = [r for r in runs if not (r.folder(out_dir) / DONE).is_file()]
    summary = StudySummary(len(runs), len(runs) - len(pending))
    for r in pending:  # half-finished (killed) or failed before: start afresh
        if r.folder(out_dir).exists():
            log.info("removing unfinished run %s", r.folder(out_dir))
            shutil.rmtree(r.folder(out_dir))
    worlds = StudyWorlds(study, out_dir)
    worlds.prepare({(r.run.disturbance, r.run.seed) for r in pending}, progress=progress)
    jobs = [_job(r, out_dir, worlds, study.evaluate) for r in pending]
    for job in jobs:
        Path(job.folder).mkdir(parents=True)
    labels = {r.id: r.label for r in runs}
    if jobs:
        stream = _dask(jobs, scheduler) if scheduler else _local(jobs, max(1, workers))
        with tqdm(total=len(runs), initial=summary.skipped, desc=f"study {study.name}",
                  unit="run", disable=not progress) as bar:
            for result in stream:
                summary.ran += 1
                if not result["ok"]:
                    summary.failed.append((result["id"], labels[result["id"]],
                                           result["message"]))
                    log.warning("run %s failed: %s", result["id"], result["message"])
                bar.update(1)
                bar.set_postfix_str(f"{len(summary.failed)} failed", refresh=False)
    table = write_tables(study, runs, out_dir)
    summary.outputs = [out_dir / "results.csv", out_dir / "curves.csv",
                       *write_plots(study, table, out_dir)]
    return summary
