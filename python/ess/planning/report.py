"""The plan on disk and on the terminal: plan.yaml (read back by the mission runner),
plan.csv (for the scanner's field software) and a short summary table."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ess.errors import InputError
from ess.fileio import atomic_path
from ess.planning.ordering import ORDERS
from ess.planning.plan import Plan, ScanningPosition
from ess.yaml_input import read_yaml

CSV_HEADER = "order,x,y,z,heading_deg"
_REQUIRED = ("scanning_positions", "path_length_m", "greedy_path_length_m",
             "estimated_mission_time_s", "coverage")


class _Flow(list):
    """A list YAML writes on one line ([x, y] points, one SP per line)."""


class _FlowMap(dict):
    pass


class _Dumper(yaml.SafeDumper):
    pass


_Dumper.add_representer(_Flow, lambda d, v: d.represent_sequence(
    "tag:yaml.org,2002:seq", v, flow_style=True))
_Dumper.add_representer(_FlowMap, lambda d, v: d.represent_mapping(
    "tag:yaml.org,2002:map", v.items(), flow_style=True))


def _plain(v: Any) -> Any:
    """Parameters as plain YAML: numpy scalars/arrays, tuples, paths, dataclasses."""
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return _plain(dataclasses.asdict(v))
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, np.ndarray):
        return _plain(v.tolist())
    if isinstance(v, (list, tuple, set)):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, Path):
        return str(v)
    return v


def _turning_points(xy: np.ndarray) -> np.ndarray:
    """The polyline's corners only: a Dijkstra path of cells is mostly straight runs."""
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if len(p) < 3:
        return p
    p = p[np.r_[True, np.any(np.diff(p, axis=0) != 0, axis=1)]]  # repeated points
    d = np.diff(p, axis=0)
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    scale = np.linalg.norm(d[:-1], axis=1) * np.linalg.norm(d[1:], axis=1)
    straight = (np.abs(cross) <= 1e-9 * scale) & (np.sum(d[:-1] * d[1:], axis=1) > 0)
    return p[np.r_[True, ~straight, True]]


def _points(xy: np.ndarray) -> list:
    return [_Flow([round(float(x), 3), round(float(y), 3)]) for x, y in np.reshape(xy, (-1, 2))]


def _sp_dict(sp: ScanningPosition) -> dict:
    return _FlowMap(x=round(float(sp.x), 3), y=round(float(sp.y), 3), z=round(float(sp.z), 3),
                    gain=int(sp.gain), coverage=round(float(sp.coverage), 4), part=int(sp.part),
                    heading_deg=round(float(sp.heading_deg), 2))


def write_plan(plan: Plan, out_dir: str | Path) -> list[Path]:
    """plan.yaml and plan.csv in out_dir, each written to a temporary name, then renamed."""
    out_dir = Path(out_dir)
    doc = {
        "scanning_positions": [_sp_dict(sp) for sp in plan.scanning_positions],
        "path_length_m": round(float(plan.path_length_m), 3),
        "greedy_path_length_m": round(float(plan.greedy_path_length_m), 3),
        "estimated_mission_time_s": round(float(plan.estimated_mission_time_s), 1),
        "coverage": round(float(plan.coverage), 4),
        "parameters": _plain(plan.parameters),
        "notes": [str(n) for n in plan.notes],
        "order": str(plan.order),  # planner.order: which order path_length_m and path_xy are
        "improved_path_length_m": (None if plan.improved_path_length_m is None
                                   else round(float(plan.improved_path_length_m), 3)),
        "path_xy": _points(_turning_points(plan.path_xy)),  # corners of the driven path
        "candidates_xy": _points(plan.candidates_xy),
    }
    yaml_path, csv_path = out_dir / "plan.yaml", out_dir / "plan.csv"
    with atomic_path(yaml_path) as tmp:
        text = yaml.dump(doc, Dumper=_Dumper, sort_keys=False, allow_unicode=True, width=100)
        tmp.write_text("# ESS prior-knowledge scan plan (thesis §3.3); SPs in visiting order\n"
                       + text, encoding="utf-8")
    rows = [CSV_HEADER] + [f"{i},{sp.x:.3f},{sp.y:.3f},{sp.z:.3f},{sp.heading_deg:.2f}"
                           for i, sp in enumerate(plan.scanning_positions, start=1)]
    with atomic_path(csv_path) as tmp:
        tmp.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return [yaml_path, csv_path]


def _get(d: Mapping, key: str, kind: type, path: Path, row: int | None = None,
         default: Any = None) -> Any:
    """d[key] as `kind` (float accepts integers; int accepts integral floats)."""
    v = d.get(key, default)
    ok = not isinstance(v, bool) and (
        isinstance(v, (int, float)) and math.isfinite(v) if kind is float else
        isinstance(v, int) or (isinstance(v, float) and v.is_integer()) if kind is int else
        isinstance(v, kind))
    if not ok:
        what = {float: "a number", int: "an integer", list: "a list", dict: "a mapping"}[kind]
        raise InputError(f"expected {what}, got {v!r}", path=path, row=row, field=key)
    return kind(v)


def _xy(doc: Mapping, key: str, path: Path) -> np.ndarray:
    pts = _get(doc, key, list, path, default=[])
    try:
        arr = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    except (TypeError, ValueError):
        raise InputError("expected a list of [x, y] points", path=path, field=key) from None
    if not np.all(np.isfinite(arr)):
        raise InputError("expected finite [x, y] points", path=path, field=key)
    return arr


def read_plan(path: str | Path) -> Plan:
    """A plan.yaml back as a Plan; InputError naming the file, the SP (row) and the field."""
    path = Path(path)
    doc = read_yaml(path, "plan file")
    if not isinstance(doc, dict):
        raise InputError(f"expected a mapping with {', '.join(_REQUIRED)}", path=path)
    for key in _REQUIRED:
        if key not in doc:
            raise InputError("missing key", path=path, field=key)
    sps = []
    for row, sp in enumerate(_get(doc, "scanning_positions", list, path), start=1):
        if not isinstance(sp, dict):
            raise InputError("expected a mapping with x, y, z, gain, coverage", path=path,
                             row=row, field="scanning_positions")
        sps.append(ScanningPosition(
            *(_get(sp, k, float, path, row) for k in ("x", "y", "z")),
            gain=_get(sp, "gain", int, path, row), coverage=_get(sp, "coverage", float, path, row),
            part=_get(sp, "part", int, path, row, 0),
            heading_deg=_get(sp, "heading_deg", float, path, row, 0.0)))
    notes = _get(doc, "notes", list, path, default=[])
    order = doc.get("order", "improved")  # plans written before planner.order: improved
    if order not in ORDERS:
        raise InputError(f"expected one of {', '.join(ORDERS)}, got {order!r}", path=path,
                         field="order")
    improved = doc.get("improved_path_length_m")
    improved = None if improved is None else _get(doc, "improved_path_length_m", float, path)
    return Plan(sps, path_length_m=_get(doc, "path_length_m", float, path),
                greedy_path_length_m=_get(doc, "greedy_path_length_m", float, path),
                path_xy=_xy(doc, "path_xy", path),
                estimated_mission_time_s=_get(doc, "estimated_mission_time_s", float, path),
                coverage=_get(doc, "coverage", float, path),
                candidates_xy=_xy(doc, "candidates_xy", path),
                parameters=_get(doc, "parameters", dict, path, default={}),
                notes=[str(n) for n in notes], order=order, improved_path_length_m=improved)


def hms(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def _lengths(plan: Plan) -> str:
    """The driven path's length and the other order's: both costs, whichever is driven."""
    greedy, improved = plan.greedy_path_length_m, plan.improved_path_length_m
    if plan.order == "greedy":
        other = "" if improved is None else (
            f"; improved order {improved:.1f} m"
            + (f", {100 * (1 - improved / greedy):.1f} % shorter" if greedy > 0 else ""))
        return f"{plan.path_length_m:.1f} m (the thesis' greedy order{other})"
    saved = f", {100 * (1 - plan.path_length_m / greedy):.1f} % shorter" if greedy > 0 else ""
    return f"{plan.path_length_m:.1f} m (greedy order {greedy:.1f} m{saved})"


def summary_table(plan: Plan, head: int = 10, tail: int = 5) -> str:
    """SP#, x, y, gain, cumulative coverage, then totals; long plans lose their middle rows."""
    sps = plan.scanning_positions
    parts = any(sp.part for sp in sps)
    lines = [f"{'SP':>4} {'x [m]':>9} {'y [m]':>9} {'gain':>9} {'coverage':>9}"
             + (f" {'part':>4}" if parts else "")]
    shown = list(range(len(sps))) if len(sps) <= head + tail + 1 else [
        *range(head), -1, *range(len(sps) - tail, len(sps))]
    for i in shown:
        if i < 0:
            lines.append(f"{'⋮':>4}   ({len(sps) - head - tail} more)")
            continue
        sp = sps[i]
        lines.append(f"{i + 1:>4} {sp.x:>9.2f} {sp.y:>9.2f} {sp.gain:>9d} "
                     f"{100 * sp.coverage:>8.1f}%" + (f" {sp.part:>4d}" if parts else ""))
    lines += ["", f"path length   {_lengths(plan)}",
              f"mission time  {hms(plan.estimated_mission_time_s)} ({len(sps)} scans + driving)",
              f"coverage      {100 * plan.coverage:.1f} %"]
    lines += [f"note: {n}" for n in plan.notes[:3]]
    if len(plan.notes) > 3:
        lines.append(f"(+{len(plan.notes) - 3} more notes in plan.yaml)")
    return "\n".join(lines)
