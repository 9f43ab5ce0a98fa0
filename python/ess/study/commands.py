"""`ess study STUDY.yaml -o DIR`: parsing and one call (see ess/study/runner.py)."""

from __future__ import annotations

from pathlib import Path


def _workers(value: str) -> int:
    import argparse

    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got '{value}'") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected 1 or more, got {n}")
    return n


def add_parsers(sub) -> None:
    study = sub.add_parser("study", help="sweep algorithm variants and settings (§4.2, §4.3): "
                                         "runs, results.csv, plots; resumes after a kill")
    study.add_argument("spec", type=Path, metavar="STUDY.yaml",
                       help="the study (see config/studies/README.md)")
    study.add_argument("-o", "--output", type=Path, required=True,
                       help="study folder (reused: finished runs are skipped)")
    study.add_argument("--workers", type=_workers, default=1,
                       help="local worker processes (default 1: a run uses both cores)")
    study.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on a Dask cluster (tcp://host:8786) instead of locally")


def _cmd_study(args) -> None:
    from ess.errors import InputError
    from ess.study.runner import run_study
    from ess.study.spec import load_study

    study = load_study(args.spec)
    summary = run_study(study, args.output, workers=args.workers, scheduler=args.scheduler)
    print(f"study {study.name}: {summary.total} runs, {summary.skipped} finished before, "
          f"{summary.ran} run now, {len(summary.failed)} failed")
    for path in summary.outputs:
        print(f"  {path}")
    for run_id, label, message in summary.failed:
        print(f"  failed {run_id} ({label}): {message}")
    if summary.failed:  # exit status 2, one line; the tables above hold the others
        raise InputError(f"{len(summary.failed)} of {summary.total} runs failed (see "
                         f"{args.output}/runs/<id>/failed.json)")


COMMANDS = {("study", None): _cmd_study}
