"""What `ess plan` writes: plan.yaml (round trip), plan.csv, the terminal summary and plan.png
(the four Fig. 3.5 cell classes where a synthetic grid puts them)."""

import re

import matplotlib.image as mpimg
import numpy as np
import pytest
import yaml
from ess.errors import InputError
from ess.planning.grid2d import FREE, OCCUPIED, UNKNOWN, Grid2D
from ess.planning.plan import Plan, ScanningPosition
from ess.planning.plot import COLOURS, plot_plan
from ess.planning.report import CSV_HEADER, read_plan, summary_table, write_plan


def make_plan(n: int = 40, seed: int = 1) -> Plan:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 40, (n, 2))
    sps = [ScanningPosition(float(x), float(y), 1.0 + 1e-4 * i, int(rng.integers(1, 9999)),
                            coverage=float(c), part=i % 2,
                            heading_deg=float(rng.uniform(-180, 180)))
           for i, ((x, y), c) in enumerate(zip(xy, np.linspace(0.2, 0.93, n)))]
    # a Dijkstra-like path: straight runs of 0.1 m cells between the corners
    corners = np.array([[0.05, 0.05], [3.05, 0.05], [3.05, 2.05], [5.05, 4.05]])
    run = [np.linspace(a, b, int(round(np.abs(b - a).max() / 0.1)) + 1)[:-1]
           for a, b in zip(corners[:-1], corners[1:])]
    path = np.vstack(run + [corners[-1:]])
    return Plan(sps, 412.3456, 480.9, path, 9123.45, 0.93456, rng.uniform(0, 40, (120, 2)),
                parameters={"seed": np.int64(3), "start": (0.05, 0.05), "z_band": (0.1, 0.9),
                            "prior": "world/model.bt"},
                notes=["N = 40 SPs larger than wanted", "second", "third", "fourth"])


def test_write_and_read_plan_round_trip(tmp_path):
    plan = make_plan()
    written = write_plan(plan, tmp_path / "out")
    assert [p.name for p in written] == ["plan.yaml", "plan.csv"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["plan.csv", "plan.yaml"]
    doc = yaml.safe_load(written[0].read_text())
    assert list(doc)[:7] == ["scanning_positions", "path_length_m", "greedy_path_length_m",
                             "estimated_mission_time_s", "coverage", "parameters", "notes"]
    assert set(doc["scanning_positions"][0]) == {"x", "y", "z", "gain", "coverage", "part",
                                                 "heading_deg"}
    back = read_plan(written[0])
    assert len(back.scanning_positions) == 40
    for a, b in zip(plan.scanning_positions, back.scanning_positions):
        assert (a.x, a.y, a.z) == pytest.approx((b.x, b.y, b.z), abs=5e-4)  # mm
        assert a.coverage == pytest.approx(b.coverage, abs=5e-5) and a.gain == b.gain
        assert a.part == b.part and a.heading_deg == pytest.approx(b.heading_deg, abs=5e-3)
    assert back.path_length_m == pytest.approx(412.346) and back.greedy_path_length_m == 480.9
    assert back.estimated_mission_time_s == pytest.approx(9123.45, abs=0.05)
    assert back.coverage == pytest.approx(0.9346)
    assert back.parameters == {"seed": 3, "start": [0.05, 0.05], "z_band": [0.1, 0.9],
                               "prior": "world/model.bt"} and back.notes == plan.notes
    # the path keeps its corners (a straight run of cells is one segment)
    np.testing.assert_allclose(back.path_xy, [[0.05, 0.05], [3.05, 0.05], [3.05, 2.05],
                                              [5.05, 4.05]], atol=1e-9)
    np.testing.assert_allclose(back.candidates_xy, plan.candidates_xy, atol=5e-4)
    assert write_plan(back, tmp_path / "again") and read_plan(tmp_path / "again" / "plan.yaml")


def test_plan_csv_columns(tmp_path):
    plan = make_plan(5)
    lines = write_plan(plan, tmp_path)[1].read_text().splitlines()
    assert lines[0] == CSV_HEADER == "order,x,y,z,heading_deg" and len(lines) == 6
    for i, (line, sp) in enumerate(zip(lines[1:], plan.scanning_positions), start=1):
        order, x, y, z, h = line.split(",")
        assert int(order) == i and re.fullmatch(r"-?\d+\.\d{3}", x)
        assert (float(x), float(y), float(z), float(h)) == pytest.approx(
            (sp.x, sp.y, sp.z, sp.heading_deg), abs=5e-3)


def test_read_plan_rejects_malformed_files(tmp_path):
    good = write_plan(make_plan(3), tmp_path)[0]
    doc = yaml.safe_load(good.read_text())
    bad = tmp_path / "bad.yaml"
    cases = [("", "expected a mapping"), ("a: [1", "not a readable plan file"),
             ({k: v for k, v in doc.items() if k != "coverage"}, "field 'coverage': missing key"),
             ({**doc, "path_length_m": "long"}, "field 'path_length_m': expected a number")]
    sps = [dict(sp) for sp in doc["scanning_positions"]]
    sps[1]["x"] = "east"
    cases.append(({**doc, "scanning_positions": sps}, "row 2: field 'x': expected a number"))
    cases.append(({**doc, "path_xy": [[1, 2, 3]]}, "field 'path_xy': expected a list of"))
    for content, message in cases:
        bad.write_text(content if isinstance(content, str) else yaml.safe_dump(content))
        with pytest.raises(InputError, match=re.escape(message)) as err:
            read_plan(bad)
        assert str(bad) in str(err.value)
    with pytest.raises(InputError, match="no such plan file"):
        read_plan(tmp_path / "absent.yaml")


def test_summary_table_totals_and_length():
    plan = make_plan(40)
    text = summary_table(plan)
    lines = text.splitlines()
    assert len(lines) <= 30 and "(25 more)" in text
    assert lines[1].split()[0] == "1" and any(line.split()[:1] == ["40"] for line in lines)
    assert "412.3 m" in text and "480.9 m" in text and "14.3 % shorter" in text
    assert "2:32:03" in text and "93.5 %" in text  # 9123.45 s; coverage 0.93456
    assert "(+1 more notes" in text
    short = summary_table(make_plan(4))
    assert "more)" not in short and len(short.splitlines()) < 15


def synthetic() -> tuple[Grid2D, np.ndarray]:
    """12 × 8 cells of 1 m, origin (-3, 2): left free, right occupied, top row unknown; the
    lower half seen. So the quadrants are the four classes of Fig. 3.5."""
    data = np.full((8, 12), FREE, np.uint8)
    data[:, 6:] = OCCUPIED
    data[7, :] = UNKNOWN
    seen = np.zeros((8, 12), bool)
    seen[:4] = True
    return Grid2D(data, 1.0, origin=(-3.0, 2.0)), seen


def test_plot_plan_colours_where_the_grid_puts_them(tmp_path):
    grid, seen = synthetic()
    sps = [ScanningPosition(-2.5, 2.5, 1.0, 10, 0.4), ScanningPosition(-2.5, 8.5, 1.0, 5, 0.6)]
    plan = Plan(sps, 6.0, 6.0, np.array([[-2.5, 2.5], [-2.5, 8.5]]), 400.0, 0.6,
                np.zeros((0, 2)))
    out = tmp_path / "fig" / "plan.png"
    fig = plot_plan(plan, grid, seen, out)
    img = mpimg.imread(out)
    assert img.shape[1] == 1600 and 300 < img.shape[0] < 2600 and img.shape[2] in (3, 4)
    assert sorted(p.name for p in out.parent.iterdir()) == ["plan.png"]
    rgb = np.round(img[..., :3] * 255).astype(int)
    ax = fig.axes[0]

    def colour_at(x, y):
        px, py = ax.transData.transform((x, y))
        return tuple(rgb[int(round(img.shape[0] - py)), int(round(px))])

    # cell centres: x = -3 + i + 0.5, y = 2 + j + 0.5
    assert colour_at(0.5, 4.5) == COLOURS["scanned free"]  # cell (3, 2)
    assert colour_at(0.5, 7.5) == COLOURS["unseen free"]  # cell (3, 5)
    assert colour_at(6.5, 3.5) == COLOURS["scanned occupied"]  # cell (9, 1)
    assert colour_at(6.5, 7.5) == COLOURS["unseen occupied"]  # cell (9, 5)
    assert colour_at(4.5, 9.5) == COLOURS["unknown"]  # top row
    magenta = np.all(np.abs(rgb - (255, 0, 255)) < 30, axis=-1)
    assert magenta[:, int(ax.transData.transform((-2.5, 5.5))[0])].any()  # the path
    with pytest.raises(ValueError, match="seen"):
        plot_plan(plan, grid, seen[:3], tmp_path / "x.png")
