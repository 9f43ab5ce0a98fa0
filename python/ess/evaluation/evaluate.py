"""`ess evaluate` as one call: score a mission folder (or a registered cloud) against the
worlds (§3.6): similarity, density, per-object 6D pose error, shifted-object detection and
the localisation error, after the first k scans as well as after all of them.

evaluate_mission(mission, truth, twin) — the simulation: the truth is the hall as it really is
(density is measured against it, as §4.1.2 says it must be), the twin is the plan the objects
are checked against (default: the truth itself, which measures the alignment error alone).
evaluate_cloud(cloud, twin) — the real case: a registered TLS cloud and the twin, no truth.
Both write out_dir atomically (evaluation.json, objects.csv, PNG figures).
"""

from __future__ import annotations

import json
import logging
import math
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ess.config import Config, load_config
from ess.errors import InputError
from ess.evaluation import figures
from ess.evaluation.classification import confusion_table, detected, truly_shifted
from ess.evaluation.coverage import read_rows
from ess.evaluation.density import Density, cumulative_density, density, plot_density
from ess.evaluation.gathered import load_gathered
from ess.evaluation.localisation import plot_localisation, read_localisation
from ess.evaluation.objects import WorldObjects, read_objects, true_shifts
from ess.evaluation.pose_error import PoseErrors, object_pose_errors
from ess.evaluation.report import write_objects_csv
from ess.evaluation.similarity import compare, compare_points
from ess.fileio import output_folder
from ess.keys import centre, coord_to_key, pack_keys, unpack_keys
from ess.maps import OccupancyMap
from ess.world.reference import read_ply
from ess.world.truth import load_truth

log = logging.getLogger(__name__)


def _check_world(path: Path, what: str, files=("objects.csv", "reference.ply")) -> None:
    """Before any work (or progress bar): a missing file is one clean message."""
    for name in files:
        if not (path / name).is_file():
            raise InputError(f"the {what} is not a built world folder (no {name}; build it "
                             "with `ess world build`)", path=path)


def _world(path: Path, what: str) -> tuple[WorldObjects, np.ndarray, np.ndarray]:
    _check_world(path, what)
    points, ids = read_ply(path / "reference.ply")
    return read_objects(path), points, ids


def _scan_counts(after, scans: int) -> list[int]:
    ks = sorted(set(after or []))
    bad = [k for k in ks if not 1 <= k <= scans]
    if bad:
        raise InputError(f"the mission has {scans} scans; cannot score after {bad[0]}",
                         field="--after")
    return ks + [scans] if not ks or ks[-1] != scans else ks


def _similarity(points: np.ndarray, truth) -> dict:
    keys = np.unique(pack_keys(coord_to_key(points.astype(np.float64), truth.resolution)))
    return compare_points(centre(unpack_keys(keys), truth.resolution), truth).as_dict()


def _step(pe: PoseErrors, dens: Density, true_xy, count: int, cfg) -> dict:
    table = confusion_table(pe.errors[:, :2], true_xy, pe.evaluable, cfg.thresholds_m,
                            cfg.borders_m)
    return {"density": {"all": dens.percentiles(), "objects": dens.percentiles(True)},
            "objects": {"total": count, "evaluable": int(pe.evaluable.sum())},
            "pose_error_percentiles": pe.percentiles(),
            "classification": {b: {t: c.as_dict() for t, c in row.items()}
                               for b, row in table.items()}}


def evaluate_mission(mission_dir, truth_dir, twin_dir=None, after=None, out_dir=None,
                     config: Config | None = None, threads: int = 0,
                     progress: bool = True) -> dict:
    """Scores a mission folder; returns what evaluation.json holds."""
    cfg = (config or load_config()).evaluation
    mission, truth_dir = Path(mission_dir), Path(truth_dir)
    twin_dir = Path(twin_dir) if twin_dir is not None else truth_dir
    out = Path(out_dir) if out_dir is not None else mission / "evaluation"
    _check_world(truth_dir, "truth", ("objects.csv", "reference.ply", "truth.npz"))
    _check_world(twin_dir, "twin")
    gathered = load_gathered(mission)
    if after and gathered.scan is None:
        raise InputError("the gathered cloud has no scan index, so it cannot be scored after "
                         "k scans", path=gathered.source, field="--after")
    ks = _scan_counts(after, gathered.scans) if gathered.scan is not None else [0]
    bar = tqdm(total=3 + 2 * len(ks), desc="evaluate", unit="step", file=sys.stderr,
               disable=not progress, leave=False)
    try:
        bar.set_postfix_str("worlds")
        truth_objs, truth_pts, truth_ids = _world(truth_dir, "truth")
        twin_objs, twin_pts, twin_ids = ((truth_objs, truth_pts, truth_ids)
                                         if twin_dir == truth_dir else _world(twin_dir, "twin"))
        true_xy = true_shifts(twin_objs, truth_objs, truth_dir / "objects.csv")
        truth = load_truth(truth_dir / "truth.npz")
        bar.update()
        bar.set_postfix_str("density")
        dens = cumulative_density(truth_pts, truth_ids, gathered.groups(ks), cfg.density_max_m,
                                  threads)
        bar.update(len(ks))
        steps, pose = [], None
        for k, d in zip(ks, dens):
            bar.set_postfix_str(f"ICP after {k} scans" if k else "ICP")
            pose = object_pose_errors(twin_objs, twin_pts, twin_ids,
                                      gathered.first(k) if k else gathered.points, cfg, threads)
            step = {"scans": k, **_step(pose, d, true_xy, len(twin_objs), cfg)}
            step["similarity_gathered"] = _similarity(gathered.first(k), truth)
            steps.append(step)
            bar.update()
        bar.set_postfix_str("models")
        models = {name: compare(OccupancyMap.read(mission / f"{name}.bt"), truth).as_dict()
                  for name in ("static", "dynamic") if (mission / f"{name}.bt").is_file()}
        coverage = mission / "coverage.csv"
        rows = read_rows(coverage) if coverage.is_file() else []
        loc_path = mission / "localisation.csv"
        loc = read_localisation(loc_path) if loc_path.is_file() else None
        bar.update()
        result = {
            "mission": str(mission), "truth": str(truth_dir), "twin": str(twin_dir),
            "gathered": {"file": gathered.source.name, "points": int(len(gathered.points)),
                         "scans": gathered.scans},
            "similarity": {"gathered": steps[-1]["similarity_gathered"], **models,
                           "per_scan": [r.__dict__ for r in rows]},
            "localisation": loc.summary() if loc is not None else None,
            "after": steps, "parameters": _parameters(cfg),
        }
        final = steps[-1]
        result |= {k: final[k] for k in ("density", "objects", "pose_error_percentiles",
                                          "classification")}
        bar.set_postfix_str("figures")
        with output_folder(out) as tmp:
            shifted = truly_shifted(true_xy)
            per_object = dens[-1].per_object(len(truth_objs), cfg.density_within_m)
            rows_of = {n: i for i, n in enumerate(truth_objs.names)}
            write_objects_csv(tmp / "objects.csv", twin_objs, pose, true_xy,
                              per_object[[rows_of[n] for n in twin_objs.names]], cfg)
            _write_json(tmp / "evaluation.json", result)
            name = truth_dir.name
            plot_density(truth_pts, dens[-1], tmp / "density.png", cfg.heatmap_cell_m,
                         cfg.density_max_m, title=f"{name}: distance of the reference to the "
                         f"gathered cloud ({gathered.source.name})")
            figures.plot_errors_on_plan(twin_objs.xy, pose.errors, shifted, pose.evaluable,
                                        tmp / "pose_errors.png")
            figures.plot_error_scatter(pose.errors, shifted, pose.evaluable,
                                       tmp / "pose_scatter.png")
            if len(ks) > 1:
                figures.plot_after(steps, tmp / "after.png")
            if loc is not None and len(loc.t):
                plot_localisation(loc, tmp / "localisation.png")
        bar.update()
    finally:
        bar.close()
    return result


def evaluate_cloud(cloud_path, twin_dir, out_dir, config: Config | None = None,
                   threads: int = 0, progress: bool = True) -> dict:
    """Scores a registered cloud against the twin alone: which objects look shifted, by how
    much, and how densely each was gathered (against the twin's surfaces: a moved object
    looks thinly covered where it should have stood)."""
    from ess.evaluation.cloud_io import read_cloud

    cfg = (config or load_config()).evaluation
    twin_dir = Path(twin_dir)
    _check_world(twin_dir, "twin")
    cloud = read_cloud(cloud_path)  # first: a bad file is one message, before any bar
    points = np.ascontiguousarray(cloud.points, np.float32)
    bar = tqdm(total=4, desc="evaluate", unit="step", file=sys.stderr, disable=not progress,
               leave=False)
    try:
        objs, ref, ids = _world(twin_dir, "twin")
        bar.update()
        dens = density(ref, ids, points, cfg.density_max_m, threads)
        bar.update()
        pose = object_pose_errors(objs, ref, ids, points, cfg, threads)
        bar.update()
        verdicts = {f"{t:g}": int(np.sum(detected(pose.errors[:, :2], t) & pose.evaluable))
                    for t in cfg.thresholds_m}
        result = {"cloud": str(cloud_path), "twin": str(twin_dir),
                  "gathered": {"points": int(len(points)),
                               "scans": int(cloud.scan.max()) + 1 if cloud.scan is not None
                               and len(cloud.scan) else None},
                  "density": {"all": dens.percentiles(), "objects": dens.percentiles(True)},
                  "objects": {"total": len(objs), "evaluable": int(pose.evaluable.sum())},
                  "shifted_at_threshold": verdicts,
                  "pose_error_percentiles": pose.percentiles(), "parameters": _parameters(cfg)}
        with output_folder(out_dir) as tmp:
            per_object = dens.per_object(len(objs), cfg.density_within_m)
            write_objects_csv(tmp / "objects.csv", objs, pose, None, per_object, cfg)
            _write_json(tmp / "evaluation.json", result)
            none = np.zeros(len(objs), bool)
            plot_density(ref, dens, tmp / "density.png", cfg.heatmap_cell_m, cfg.density_max_m,
                         title=f"{Path(cloud_path).name} against the twin {twin_dir.name}")
            figures.plot_errors_on_plan(objs.xy, pose.errors, none, pose.evaluable,
                                        tmp / "pose_errors.png")
            figures.plot_error_scatter(pose.errors, none, pose.evaluable,
                                       tmp / "pose_scatter.png")
        bar.update()
    finally:
        bar.close()
    return result


def _parameters(cfg) -> dict:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in cfg.__dict__.items()}


def _clean(value):
    """JSON has no NaN or inf: they become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def _write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(_clean(data), indent=1) + "\n")
