"""The study's figures, chosen from the factors present (PNG, matplotlib Figure API).

by_<setting>.png  Fig. 4.11: S_M per algorithm variant, one series per value of a setting
                  (sensor height, disturbance, ...), mean over seeds and the other settings
compare.png       Fig. 4.12: one row per compared algorithm aspect (first SP, dims, parts,
                  ...): S_M of the variants that differ only in it, mean ± min/max over seeds
curves.png        Fig. 4.13: S_M after each scan, one line per variant, mean over seeds
accuracy.png      Table 4.2 / Fig. 4.24, for a study that evaluates: the shifted-object
                  detection's accuracy against the threshold, one panel per truth border,
                  one line per variant and scan count scored, mean over seeds
S_M is Eq. 3.8 of the gathered TLS data (the score §4.2 compares).
"""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np

from ess.fileio import atomic_path
from ess.study.results import PK_TOTAL, ResultTable
from ess.study.spec import VARIANT, Study

METRIC = "SM_tls"
# Counts of SPs: compared as the plan's total (pk_sps_total), as §4.2.2 compares the model
# division "only for the same total number of SPs".
COUNT_KEYS = ("planner.sps", "nbs.max_sps")


def _short(key: str, value) -> str:
    if key == "pk":
        return "PK" if value else "no PK"
    if key == VARIANT or (isinstance(value, str) and key != "planner.first"):
        return str(value)
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return f"{key.rpartition('.')[2]}={text}"


def _group(rows: list[dict], keys: list[str]) -> dict[tuple, list[dict]]:
    out: dict[tuple, list[dict]] = {}
    for row in rows:
        out.setdefault(tuple(repr(row[k]) for k in keys), []).append(row)
    return out


def _stats(rows: list[dict]) -> tuple[float, float, float]:
    values = [r[METRIC] for r in rows if math.isfinite(r[METRIC])]
    if not values:
        return math.nan, math.nan, math.nan
    return float(np.mean(values)), min(values), max(values)


def _values(rows: list[dict], key: str) -> list:
    return list(dict.fromkeys(r[key] for r in rows))


def _tick(rows: list[dict], keys: list[str]) -> str:
    return "\n".join(_short(k, rows[0][k]) for k in keys) or "all"


def _markers(ax, groups: dict, keys: list[str], series_key: str, series: list) -> None:
    """One marker with a min/max bar per series value at each x group (Fig. 4.11/4.12)."""
    width = 0.7 / max(len(series), 1)
    for j, value in enumerate(series):
        xs, mean, lo, hi = [], [], [], []
        for i, rows in enumerate(groups.values()):
            chosen = [r for r in rows if r[series_key] == value]
            m, a, b = _stats(chosen)
            if chosen and math.isfinite(m):
                xs.append(i - 0.35 + width * (j + 0.5))
                mean.append(m)
                lo.append(m - a)
                hi.append(b - m)
        ax.errorbar(xs, mean, yerr=[lo, hi], fmt="o", ms=4, capsize=2,
                    label=_short(series_key, value))
    ticks = [_tick(rows, keys) for rows in groups.values()]
    ax.set_xticks(range(len(ticks)))
    ax.set_xticklabels(ticks, fontsize="x-small", rotation=90 if len(ticks) > 6 else 0)
    ax.set_xlim(-0.6, len(ticks) - 0.4)
    ax.set_ylabel("Similarity score $S_M$")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize="small", title=series_key, title_fontsize="small")


def _figure(width: float, height: float):
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=100, layout="constrained")


def _save(fig, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    return path


def plot_by_setting(table: ResultTable, setting: str, path: Path, title: str) -> Path:
    """Fig. 4.11: x = algorithm variants, one series per value of `setting`."""
    keys = [f for f in table.factors if f in table.algorithm and f not in table.derived]
    groups = _group(table.rows, keys)
    fig = _figure(max(8.0, 0.5 * len(groups) + 3), 4.8)
    ax = fig.add_subplot()
    _markers(ax, groups, keys, setting, _values(table.rows, setting))
    ax.set_xlabel("Algorithm variants")
    ax.set_title(f"{title}: $S_M$ for each {setting} (mean, min–max over seeds and settings)")
    return _save(fig, path)


def compared_aspects(table: ResultTable) -> list[tuple[str, list[str]]]:
    """(aspect, the factors whose x groups it is compared within) for Fig. 4.12's rows."""
    out = []
    for aspect in table.factors:
        if (aspect not in table.algorithm or aspect == VARIANT or aspect in COUNT_KEYS
                or len(_values(table.rows, aspect)) < 2):
            continue
        drop = {aspect, *COUNT_KEYS} | ({VARIANT} if aspect in table.derived else set())
        keys = [f for f in table.factors if f not in drop] + [PK_TOTAL]
        groups = _group(table.rows, keys)
        if any(len(_values(rows, aspect)) > 1 for rows in groups.values()):
            out.append((aspect, keys))
    return out


def plot_compare(table: ResultTable, path: Path, title: str) -> Path | None:
    """Fig. 4.12: one row per compared algorithm aspect."""
    aspects = compared_aspects(table)
    if not aspects:
        return None
    panels = []
    for aspect, keys in aspects:
        groups = {k: rows for k, rows in _group(table.rows, keys).items()
                  if len(_values(rows, aspect)) > 1}  # only variants that differ in it
        panels.append((aspect, keys, groups))
    widest = max(len(g) for _, _, g in panels)
    fig = _figure(max(8.0, 0.5 * widest + 3), 3.6 * len(panels))
    for n, (aspect, keys, groups) in enumerate(panels, start=1):
        ax = fig.add_subplot(len(panels), 1, n)
        _markers(ax, groups, keys, aspect, _values(table.rows, aspect))
        ax.set_title(f"compared: {aspect}", fontsize="medium")
    ax.set_xlabel("Algorithm variants and settings")
    fig.suptitle(f"{title}: $S_M$ by strategy (mean, min–max over seeds)")
    return _save(fig, path)


def plot_curves(table: ResultTable, path: Path, title: str) -> Path:
    """Fig. 4.13: mean S_M over seeds after each scan, one line per variant."""
    keys = [f for f in table.factors if f not in table.derived]
    groups = _group(table.rows, keys)
    fig = _figure(9.0, 5.0)
    ax = fig.add_subplot()
    for rows in groups.values():
        by_scan: dict[int, list[float]] = {}
        for r in rows:
            for c in table.curves.get(r["id"], []):
                if math.isfinite(c.SM_tls):
                    by_scan.setdefault(c.scan, []).append(c.SM_tls)
        scans = sorted(by_scan)
        label = " - ".join(_short(k, rows[0][k]) for k in keys) or "all runs"
        ax.plot(scans, [np.mean(by_scan[s]) for s in scans], marker="o", ms=3, lw=1.3,
                label=label)
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))
    ax.set_xlabel("Number of scans")
    ax.set_ylabel("Similarity score $S_M$")
    ax.set_title(f"{title}: $S_M$ after each scan (mean over seeds)")
    ax.grid(True, alpha=0.3)
    if groups:
        ax.legend(fontsize="x-small", ncol=1 + len(groups) // 12)
    return _save(fig, path)


def plot_accuracy(table: ResultTable, evaluation_csv: Path, path: Path,
                  title: str) -> Path | None:
    """accuracy.png from evaluation.csv (module doc); None when it has no rows."""
    if not evaluation_csv.is_file():
        return None
    with evaluation_csv.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return None
    keys = [k for k in table.factors if k not in table.derived]
    borders = list(dict.fromkeys(r["border_m"] for r in rows))
    fig = _figure(3.4 * len(borders) + 3.5, 4.2)
    axes = [fig.add_subplot(1, len(borders), i + 1) for i in range(len(borders))]
    lines: dict[tuple, dict[str, dict[float, list[float]]]] = {}
    for r in rows:
        acc = float(r["accuracy"]) if r["accuracy"] not in ("", "nan") else math.nan
        if math.isfinite(acc):
            line = lines.setdefault((*(r[k] for k in keys), int(r["scans"])), {})
            line.setdefault(r["border_m"], {}).setdefault(float(r["threshold_m"]), []).append(acc)
    for key, by_border in lines.items():
        label = " - ".join([*(str(v) for v in key[:-1]), f"{key[-1]} scans"])
        for ax, border in zip(axes, borders, strict=True):
            points = sorted(by_border.get(border, {}).items())
            if points:
                ax.plot([t for t, _ in points], [np.mean(a) for _, a in points], marker="o",
                        ms=3, lw=1.2, label=label)
    thresholds = sorted({float(r["threshold_m"]) for r in rows})
    for ax, border in zip(axes, borders, strict=True):
        ax.set_xscale("log")
        ax.set_xticks(thresholds, [f"{t:g}" for t in thresholds])
        ax.minorticks_off()
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("Threshold (m)")
        ax.set_title(f"border {border}" + ("" if border == "none" else " m"), fontsize="medium")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("Accuracy")
    fig.legend(*axes[0].get_legend_handles_labels(), fontsize="x-small", loc="outside right")
    fig.suptitle(f"{title}: shifted-object detection (mean over seeds)")
    return _save(fig, path)


def _file_name(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", key)


def write_plots(study: Study, table: ResultTable, out_dir: str | Path) -> list[Path]:
    """The figures that the factors allow; none before any run has finished."""
    out_dir = Path(out_dir)
    if not table.rows:
        return []
    written = [plot_curves(table, out_dir / "curves.png", study.name)]
    for factor in table.factors:
        if (factor not in table.algorithm and factor not in table.derived
                and len(_values(table.rows, factor)) > 1):
            written.append(plot_by_setting(table, factor,
                                           out_dir / f"by_{_file_name(factor)}.png", study.name))
    compare = plot_compare(table, out_dir / "compare.png", study.name)
    accuracy = plot_accuracy(table, out_dir / "evaluation.csv", out_dir / "accuracy.png",
                             study.name)
    return written + [p for p in (compare, accuracy) if p]
