"""A study's runs on disk: stable ids, readable labels, and the files that say how a run ended.

DIR/runs/<id>/mission/   the mission folder (ess simulate's)
DIR/runs/<id>/done.json  written atomically LAST: the run is finished (overrides, stop, wall)
DIR/runs/<id>/failed.json  the run raised: the message (the study went on without it)
A folder without done.json is half-finished (the study was killed) and is run again.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from ess.errors import InputError
from ess.fileio import atomic_path
from ess.study.spec import Run, Study

DONE, FAILED, MISSION = "done.json", "failed.json", "mission"


def _part(key: str, value) -> str:
    """One axis value in a label: a set's label as it is, a config value as key=value."""
    if key == "pk":
        return "PK" if value else "no PK"
    if isinstance(value, str):
        return value
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return f"{key.rpartition('.')[2]}={text}"


@dataclass(frozen=True)
class StudyRun:
    """A Run with its id (a hash of what makes the mission, stable across sessions) and label."""

    id: str
    label: str
    run: Run

    @classmethod
    def of(cls, run: Run) -> StudyRun:
        what = {"values": run.values, "overrides": run.overrides, "disturbance": run.disturbance,
                "pk": run.pk, "seed": run.seed}
        text = json.dumps(what, sort_keys=True, default=repr)
        digest = hashlib.sha256(text.encode()).hexdigest()[:10]
        parts = [_part(k, v) for k, v in run.values.items()]
        return cls(digest, " | ".join([*parts, f"seed {run.seed}"]), run)

    def folder(self, out_dir: Path) -> Path:
        return Path(out_dir) / "runs" / self.id

    def record(self) -> dict:
        """What done.json and failed.json hold about the run itself."""
        r = self.run
        return {"id": self.id, "label": self.label, "values": r.values, "seed": r.seed,
                "disturbance": r.disturbance, "pk": r.pk, "overrides": r.overrides}


def study_runs(study: Study) -> list[StudyRun]:
    runs = [StudyRun.of(r) for r in study.runs()]
    ids = [r.id for r in runs]
    if len(set(ids)) < len(ids):  # two identical combinations: one folder would serve both
        raise InputError("two runs are the same combination (repeated axis values?)",
                         path=study.path, field="axes")
    return runs


def write_json(path: Path, data: dict) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=1, default=repr) + "\n", encoding="utf-8")


def read_done(folder: Path) -> dict | None:
    """done.json of a finished run, or None."""
    path = Path(folder) / DONE
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise InputError(f"unreadable run record: {err}", path=path) from None
