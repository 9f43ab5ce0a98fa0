"""coverage.csv (similarity after each scan) and its plot coverage.png (Fig. 4.13 style).

The mission appends one row per scan and flushes it to disk at once, so a crashed or killed
mission keeps every row it finished. A row counts only once its newline is written: a torn
last line (the crash came mid-write) is dropped by the reader.

The scores of both scanners (§4.2.1): the TLS (its gathered points, and the static model
approximated from the LiDAR) and the LiDAR's dynamic model (S_dynamic, SM_dynamic). Files
written before those two columns existed still read; their dynamic scores are NaN.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import astuple, dataclass, fields
from pathlib import Path

from ess.errors import InputError
from ess.fileio import atomic_path

PHASES = ("PK", "NBS", "frontier")  # frontier: a goal of the §4.1 baseline (no scans)


@dataclass(frozen=True)
class CoverageRow:
    scan: int  # 1-based scan number (the frontier baseline: reached goal number)
    phase: str  # "PK" (planned ahead from prior knowledge), "NBS" (chosen online), "frontier"
    x: float
    y: float
    t_s: float  # mission time at the end of the scan
    S_tls: float  # Eq. 3.7 of the gathered TLS points
    SM_tls: float  # Eq. 3.8 of the gathered TLS points
    S_static: float  # Eq. 3.7 of the approximated static model
    SM_static: float  # Eq. 3.8 of the approximated static model
    S_dynamic: float = math.nan  # Eq. 3.7 of the LiDAR's dynamic model (NaN: not recorded)
    SM_dynamic: float = math.nan  # Eq. 3.8 of the LiDAR's dynamic model

    def __post_init__(self) -> None:
        if self.phase not in PHASES:
            raise ValueError(f"phase must be one of {PHASES}, got {self.phase!r}")


HEADER = [f.name for f in fields(CoverageRow)]
# The header before the LiDAR's scores were recorded: read, its dynamic scores NaN.
HEADER_NO_DYNAMIC = HEADER[:-2]


def _format(value) -> str:
    # repr of a float is the shortest text that reads back to the same number.
    return repr(float(value)) if isinstance(value, float) else str(value)


def append_row(path: str | os.PathLike, row: CoverageRow) -> None:
    """Appends a row (writing the header first into a new or empty file) and syncs it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+", newline="") as f:
        f.seek(0)
        text = f.read()
        complete = text[:text.rfind("\n") + 1]
        first = complete.split("\n", 1)[0].rstrip("\r")
        if first and first.split(",") != HEADER:
            raise InputError(f"not a coverage file (header {first!r}, expected "
                             f"{','.join(HEADER)!r})", path=path)
        if len(complete) < len(text):  # a torn row from a crash: drop it before appending
            f.truncate(len(complete))
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        if not first:
            writer.writerow(HEADER)
        writer.writerow([_format(v) for v in astuple(row)])
        f.write(buf.getvalue())  # one write per row: a crash tears at most this row
        f.flush()
        os.fsync(f.fileno())


def _parse(record: dict, path: Path, line: int) -> CoverageRow:
    values = {}
    for field in fields(CoverageRow):
        if field.name not in record and field.name not in HEADER_NO_DYNAMIC:
            continue  # a file of the older header: the default (NaN)
        text = record.get(field.name)
        if text is None:
            raise InputError("missing value", path=path, row=line, field=field.name)
        try:
            values[field.name] = {"int": int, "float": float}.get(field.type, str)(text)
        except ValueError:
            raise InputError(f"expected a number, got {text!r}", path=path, row=line,
                             field=field.name) from None
    try:
        return CoverageRow(**values)
    except ValueError as err:
        raise InputError(str(err), path=path, row=line, field="phase") from None


def read_rows(path: str | os.PathLike) -> list[CoverageRow]:
    """Rows of a coverage.csv; a torn last line (no newline yet) is ignored."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise InputError(f"cannot read coverage file: {err.strerror}", path=path) from None
    complete = text[:text.rfind("\n") + 1]
    reader = csv.DictReader(io.StringIO(complete))
    if reader.fieldnames is None:
        return []
    if reader.fieldnames not in (HEADER, HEADER_NO_DYNAMIC):
        raise InputError(f"unexpected header {','.join(reader.fieldnames)!r}, expected "
                         f"{','.join(HEADER)!r}", path=path, row=1)
    return [_parse(rec, path, i) for i, rec in enumerate(reader, start=2)]


# Fig. 4.13 style: one colour per data source, solid S and dashed S_M.
# {} is the name of the data source (`sources` of plot_coverage).
_SERIES = (("S_tls", "{}, $S$", "tab:blue", "-", "o", 0),
           ("SM_tls", "{}, $S_M$", "tab:blue", "--", "s", 0),
           ("S_static", "{}, $S$", "tab:red", "-", "o", 1),
           ("SM_static", "{}, $S_M$", "tab:red", "--", "s", 1),
           ("S_dynamic", "LiDAR dynamic model, $S$", "tab:green", "-", "o", 2),
           ("SM_dynamic", "LiDAR dynamic model, $S_M$", "tab:green", "--", "s", 2))
_SHADE = {"PK": ("#dbe9f6", "PK scans (planned ahead)"),
          "NBS": ("#fdebd3", "NBS scans (chosen online)"),
          "frontier": ("#e2f2dc", "frontier goals reached")}


def plot_coverage(rows: list[CoverageRow], path_png: str | os.PathLike, title: str = "",
                  sources: tuple[str, str] = ("TLS data", "static model"),
                  xlabel: str = "Number of scans") -> None:
    """Similarity vs scan number, PK and NBS scans shaded apart; written atomically.
    sources: what the *_tls and *_static columns hold (the frontier baseline: the gathered
    LiDAR points and the LiDAR map)."""
    # Figure API without pyplot: no global state, no GUI backend, safe in worker processes.
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=(8.0, 4.5), dpi=100, layout="constrained")
    ax = fig.add_subplot()
    # Each scan owns [n - 0.5, n + 0.5]; runs of one phase are shaded as one band.
    start = 0
    for i in range(1, len(rows) + 1):
        if i == len(rows) or rows[i].phase != rows[start].phase:
            ax.axvspan(rows[start].scan - 0.5, rows[i - 1].scan + 0.5, lw=0,
                       color=_SHADE[rows[start].phase][0], zorder=0)
            start = i
    scans = [r.scan for r in rows]
    handles = []
    for name, label, color, style, marker, source in _SERIES:
        values = [getattr(r, name) for r in rows]
        if rows and not any(map(math.isfinite, values)) and name.endswith("_dynamic"):
            continue  # a file from before the LiDAR's scores were recorded (or the baseline)
        (line,) = ax.plot(scans, values, color=color, ls=style, marker=marker, ms=3.5,
                          lw=1.4, label=label.format(*sources[source:source + 1]))
        handles.append(line)
    handles += [Patch(color=c, label=text) for phase, (c, text) in _SHADE.items()
                if any(r.phase == phase for r in rows)]
    finite = [v for r in rows for v in astuple(r)[5:] if math.isfinite(v)]
    ax.set_ylim(min([0.0, *finite]) - 0.02, max([1.0, *finite]) + 0.02)
    if rows:
        ax.set_xlim(min(scans) - 0.5, max(scans) + 0.5)
    else:
        ax.text(0.5, 0.5, "no scans yet", ha="center", va="center", transform=ax.transAxes)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))
    ax.set_xlabel(xlabel)
    ax.set_ylabel("Similarity score")
    ax.set_title(title or "Similarity score after each scan")
    ax.grid(True, alpha=0.3)
    ax.legend(handles=handles, loc="best", fontsize="small", framealpha=0.9)
    with atomic_path(path_png) as tmp:
        fig.savefig(tmp, format="png")
