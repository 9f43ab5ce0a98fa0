"""coverage.csv round trip, crash tolerance, and the coverage.png plot."""

from __future__ import annotations

import math
import struct

import pytest
from ess.errors import InputError
from ess.evaluation import CoverageRow, append_row, plot_coverage, read_rows
from ess.evaluation.coverage import HEADER


def rows(n: int = 6, pk: int = 3) -> list[CoverageRow]:
    return [CoverageRow(i, "PK" if i <= pk else "NBS", 1.05 * i, -2.5 + i / 3, 61.7 * i,
                        0.1 * i, 0.12 * i - 0.01, 0.08 * i, 0.1 * i + 1 / 3, 0.05 * i,
                        0.04 * i - 0.02)
            for i in range(1, n + 1)]


def png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def test_round_trip_is_exact(tmp_path):
    path = tmp_path / "mission" / "coverage.csv"
    for r in rows():
        append_row(path, r)
    assert path.read_text().splitlines()[0] == ",".join(HEADER)
    assert read_rows(path) == rows()


def test_torn_last_line_after_a_crash(tmp_path):
    path = tmp_path / "coverage.csv"
    for r in rows(4):
        append_row(path, r)
    with open(path, "a") as f:
        f.write("5,NBS,1.2,3.4,5")  # the mission died mid-write
    assert read_rows(path) == rows(4)
    append_row(path, rows(5)[4])  # a resumed mission drops the torn row first
    assert read_rows(path) == rows(5)
    path.write_text(",".join(HEADER)[:7])  # died while writing the header
    assert read_rows(path) == []
    append_row(path, rows(1)[0])
    assert read_rows(path) == rows(1)


def test_nan_and_bad_files(tmp_path):
    path = tmp_path / "coverage.csv"
    r = CoverageRow(1, "PK", 0.0, 0.0, 0.0, math.nan, 0.5, math.nan, 0.25)
    append_row(path, r)
    back = read_rows(path)[0]
    assert math.isnan(back.S_tls) and back.SM_tls == 0.5
    (tmp_path / "empty.csv").write_text("")
    assert read_rows(tmp_path / "empty.csv") == []
    bad = tmp_path / "bad.csv"
    bad.write_text(",".join(HEADER) + "\n1,PK,0,0,0,0.1,0.1,x,0.1,0.1,0.1\n")
    with pytest.raises(InputError, match=r"bad.csv: row 2: field 'S_static'"):
        read_rows(bad)
    bad.write_text(",".join(HEADER) + "\n1,XY,0,0,0,0.1,0.1,0.1,0.1,0.1,0.1\n")
    with pytest.raises(InputError, match="field 'phase'"):
        read_rows(bad)
    other = tmp_path / "other.csv"
    other.write_text("a,b\n1,2\n")
    with pytest.raises(InputError, match="header"):
        read_rows(other)
    with pytest.raises(InputError, match="not a coverage file"):
        append_row(other, r)
    assert other.read_text() == "a,b\n1,2\n"  # left as it was
    with pytest.raises(InputError, match="cannot read"):
        read_rows(tmp_path / "none.csv")
    with pytest.raises(ValueError, match="phase"):
        CoverageRow(1, "pk", 0, 0, 0, 0, 0, 0, 0)


def test_plot_written_atomically_with_sensible_size(tmp_path):
    png = tmp_path / "coverage.png"
    plot_coverage(rows(40, 15), png, "sample hall: 15 PK + 25 NBS")
    w, h = png_size(png)
    assert (w, h) == (800, 450)
    assert 20_000 < png.stat().st_size < 1_000_000
    assert [p.name for p in tmp_path.iterdir()] == ["coverage.png"]  # no temporary left


@pytest.mark.parametrize("case", ["single", "nbs_only", "nan", "empty"])
def test_plot_edge_cases(tmp_path, case):
    data = {"single": rows(1), "nbs_only": rows(3, pk=0),
            "nan": [CoverageRow(1, "PK", 0, 0, 0, math.nan, -0.3, 0.2, math.nan)],
            "empty": []}[case]
    png = tmp_path / "c.png"
    plot_coverage(data, png)
    assert png_size(png) == (800, 450)
