"""DIR/results.csv (one row per finished run) and DIR/curves.csv (one row per run per scan).

Both are written again from the run folders at the end of every `ess study`, atomically, so
they hold exactly the runs that finished (done.json), whatever was killed or failed before.

A *factor* is a column that tells runs apart: every axis (a named axis or the variants list
by its label) and every config key a variant sets that differs between variants (so §4.2.2's
labelled Table 4.5 variants can still be compared by planner.first, planner.dims, ...).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ess.evaluation.coverage import HEADER as COVERAGE_HEADER
from ess.evaluation.coverage import CoverageRow, read_rows
from ess.fileio import atomic_path
from ess.study.runs import MISSION, StudyRun, read_done
from ess.study.spec import VARIANT, Study

ALGORITHM_SECTIONS = ("planner", "nbs", "mission")  # what the algorithm is, not the setting
METRICS = ("scans", "t_s", "S_tls", "SM_tls", "S_static", "SM_static")
PK_TOTAL = "pk_sps_total"  # PK SPs of the whole plan: planner.sps per part × parts


@dataclass
class ResultTable:
    rows: list[dict]  # id, label, factors, pk_sps_total, seed, metrics, stop_reason, wall_s
    factors: list[str]
    algorithm: set[str]  # factors that are algorithm aspects (Fig. 4.12), others settings
    derived: set[str]  # factors that are keys set inside a variant (not axes of their own)
    curves: dict[str, list[CoverageRow]] = field(default_factory=dict)

    @property
    def columns(self) -> list[str]:
        return ["id", "label", *self.factors, PK_TOTAL, "seed", *METRICS, "stop_reason",
                "wall_s"]


def _is_algorithm_key(key: str) -> bool:
    return key == "pk" or key.partition(".")[0] in ALGORITHM_SECTIONS


def factors_of(study: Study, runs: list[StudyRun]) -> tuple[list[str], set[str], set[str]]:
    """(factor names, the algorithm ones, the derived ones) of a study."""
    names = [a.name for a in study.axes]
    algorithm = set()
    for a in study.axes:
        keys = {k for s in a.overrides for k in s} if a.named else {a.name}
        if a.name == VARIANT or all(_is_algorithm_key(k) for k in keys):
            algorithm.add(a.name)
    derived = []
    for key in dict.fromkeys(k for r in runs for k in r.run.set_by_variant):
        values = {repr(r.run.set_by_variant.get(key)) for r in runs}
        if len(values) > 1 and key not in names:
            derived.append(key)
    algorithm |= {k for k in derived if _is_algorithm_key(k)}
    return names + derived, algorithm, set(derived)


def _pk_total(mission: Path, pk: bool) -> int:
    if not pk:
        return 0
    planner = yaml.safe_load((mission / "config.yaml").read_text(encoding="utf-8"))["planner"]
    return int(planner["sps"]) * int(planner["parts"])


def collect(study: Study, runs: list[StudyRun], out_dir: Path) -> ResultTable:
    """The finished runs of `study` in out_dir, in the study's order."""
    factors, algorithm, derived = factors_of(study, runs)
    table = ResultTable([], factors, algorithm, derived)
    for r in runs:
        folder = r.folder(out_dir)
        done = read_done(folder)
        if done is None:
            continue
        mission = folder / MISSION
        coverage = mission / "coverage.csv"
        rows = read_rows(coverage) if coverage.is_file() else []
        last = rows[-1] if rows else None
        row = {"id": r.id, "label": r.label}
        for name in factors:
            row[name] = r.run.values[name] if name in r.run.values else \
                r.run.set_by_variant.get(name)
        row[PK_TOTAL] = _pk_total(mission, r.run.pk)
        row["seed"] = r.run.seed
        row["scans"] = last.scan if last else 0
        for metric in METRICS[1:]:
            row[metric] = getattr(last, metric) if last else math.nan
        row["stop_reason"] = done.get("stop_reason", "")
        row["wall_s"] = float(done.get("wall_s", math.nan))
        table.rows.append(row)
        table.curves[r.id] = rows
    return table


def _text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return "" if value is None else str(value)


def _write_csv(path: Path, header: list[str], rows) -> None:
    with atomic_path(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(header)
        writer.writerows([_text(v) for v in row] for row in rows)


EVALUATION_COLUMNS = ["scans", "border_m", "threshold_m", "tn", "fp", "fn", "tp",
                      "not_evaluable", "accuracy", "sensitivity", "precision", "evaluable",
                      "density_p50_m", "median_abs_dx_m", "median_abs_dy_m", "median_abs_dz_m"]


def evaluation_rows(table: ResultTable, out_dir: Path):
    """evaluation.csv rows: per run, per scan count it was scored after, per border and
    threshold, the confusion matrix (Table 4.7) with the alignment and density figures."""
    for row in table.rows:
        path = out_dir / "runs" / row["id"] / MISSION / "evaluation" / "evaluation.json"
        if not path.is_file():
            continue
        result = json.loads(path.read_text(encoding="utf-8"))
        for step in result["after"]:
            pct = step["pose_error_percentiles"]
            common = [step["objects"]["evaluable"], step["density"]["objects"].get("p50"),
                      *(pct.get(a, {}).get("median_abs") for a in ("dx", "dy", "dz"))]
            for border, by_threshold in step["classification"].items():
                for threshold, c in by_threshold.items():
                    yield [row["id"], row["label"], *(row[f] for f in table.factors),
                           row["seed"], step["scans"], border, threshold,
                           *(c[k] for k in ("tn", "fp", "fn", "tp", "not_evaluable",
                                            "accuracy", "sensitivity", "precision")), *common]


def write_tables(study: Study, runs: list[StudyRun], out_dir: str | Path) -> ResultTable:
    """results.csv and curves.csv (and evaluation.csv for a study that evaluates) from the
    finished runs; returns the table for the plots."""
    out_dir = Path(out_dir)
    table = collect(study, runs, out_dir)
    if study.evaluate is not None:
        _write_csv(out_dir / "evaluation.csv",
                   ["id", "label", *table.factors, "seed", *EVALUATION_COLUMNS],
                   evaluation_rows(table, out_dir))
    cols = table.columns
    _write_csv(out_dir / "results.csv", cols, ([row[c] for c in cols] for row in table.rows))
    curve_rows = ([rid, *(getattr(c, h) for h in COVERAGE_HEADER)]
                  for rid, rows in table.curves.items() for c in rows)
    _write_csv(out_dir / "curves.csv", ["id", *COVERAGE_HEADER], curve_rows)
    return table

