"""objects.csv of an evaluation and the summary table `ess evaluate` prints."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from ess.evaluation.classification import detected, truly_shifted
from ess.evaluation.objects import WorldObjects
from ess.evaluation.pose_error import PoseErrors
from ess.fileio import atomic_path


def _num(v: float, fmt: str = ".5f") -> str:
    return "" if not math.isfinite(v) else format(v, fmt)


def write_objects_csv(path: Path, objs: WorldObjects, pose: PoseErrors, true_xy, density,
                      cfg) -> None:
    """One row per twin object: its pose error (blank when not evaluable), the points behind
    it, the true shift and whether it is shifted (simulation only), the share of its surface
    gathered within each distance, and the verdict at each threshold (1 shifted, 0 not,
    blank: not evaluable)."""
    within = [f"gathered_within_{w * 100:g}cm" for w in cfg.density_within_m]
    verdicts = {t: detected(pose.errors[:, :2], t) for t in cfg.thresholds_m}
    header = ["name", "kind", "x", "y", "evaluable", "crop_points", "surface_points",
              "inliers", "observed", "fitness", "dx", "dy", "dz", "droll_deg", "dpitch_deg",
              "dyaw_deg"]
    if true_xy is not None:
        header += ["true_dx", "true_dy", "shifted"]
        shifted = truly_shifted(true_xy)
    header += within + [f"shifted_at_{t:g}" for t in cfg.thresholds_m]
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for k, name in enumerate(objs.names):
            e = pose.errors[k]
            row = [name, objs.kinds[k], f"{objs.xy[k, 0]:.3f}", f"{objs.xy[k, 1]:.3f}",
                   int(pose.evaluable[k]), int(pose.crop_points[k]), int(pose.surface_points[k]),
                   int(pose.inliers[k]), f"{pose.observed[k]:.3f}", _num(pose.fitness[k], ".3e"),
                   *(_num(v) for v in e[:3]), *(_num(math.degrees(v), ".4f") for v in e[3:])]
            if true_xy is not None:
                row += [f"{true_xy[k, 0]:.5f}", f"{true_xy[k, 1]:.5f}", int(shifted[k])]
            row += [_num(v, ".3f") for v in density[k]]
            row += [int(verdicts[t][k]) if pose.evaluable[k] else "" for t in cfg.thresholds_m]
            w.writerow(row)


def _f(v, fmt=".3f") -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def summary_table(result: dict) -> str:
    """The terminal summary: similarity, density, alignment and the confusion matrices."""
    lines = []
    sim = result.get("similarity", {})
    for name, s in sim.items():
        if isinstance(s, dict) and "S_M" in s:
            lines.append(f"similarity {name:9s} S = {_f(s['S'])}  S_M = {_f(s['S_M'])}  "
                         f"(Ho {s['Ho']:,}, Mo {s['Mo']:,}, Mf {s['Mf']:,}, Uo {s['Uo']:,})")
    dens = result["density"]["objects"]
    if dens:
        lines.append(f"density (objects' reference points, m): median {_f(dens['p50'], '.4f')}, "
                     f"p90 {_f(dens['p90'], '.4f')}, p99 {_f(dens['p99'], '.4f')}")
    o = result["objects"]
    med = {a: result["pose_error_percentiles"].get(a, {}).get("median_abs") for a in
           ("dx", "dy", "dz")}
    lines.append(f"objects: {o['evaluable']} of {o['total']} evaluable; median |error| "
                 f"x {_f(med['dx'], '.4f')} y {_f(med['dy'], '.4f')} z {_f(med['dz'], '.4f')} m")
    if "shifted_at_threshold" in result:
        lines.append("shifted at threshold: " + ", ".join(
            f"{t} m: {n}" for t, n in result["shifted_at_threshold"].items()))
    steps = result.get("after") or []
    if steps and "classification" in steps[-1]:
        lines.append(f"{'scans':>5} {'border':>6} {'thr [m]':>7} {'TN':>4} {'FP':>4} "
                     f"{'FN':>4} {'TP':>4} {'n/e':>4} {'acc':>6} {'sens':>6} {'prec':>6}")
        for step in steps:  # every border for the last step, the plain one for earlier ones
            table = step["classification"]
            borders = table if step is steps[-1] else {"none": table["none"]}
            for border, row in borders.items():
                for t, c in row.items():
                    lines.append(f"{step['scans']:>5} {border:>6} {t:>7} {c['tn']:>4} "
                                 f"{c['fp']:>4} {c['fn']:>4} {c['tp']:>4} "
                                 f"{c['not_evaluable']:>4} {_f(c['accuracy']):>6} "
                                 f"{_f(c['sensitivity']):>6} {_f(c['precision']):>6}")
    loc = result.get("localisation")
    if loc:
        lines.append("localisation error (rms): " + ", ".join(
            f"{a} {_f(v['rms'], '.4f')}" for a, v in loc.items()))
    return "\n".join(lines)



