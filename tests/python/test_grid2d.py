"""Grid2D through the Python wrapper: hand-checked small grids, then the real geb079 map."""

from pathlib import Path

import numpy as np
import pytest
from ess.planning.grid2d import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    Grid2D,
    RayOffsets,
    bresenham_line,
    circle_points,
)

GEB079 = Path("/work/shared/data/real/octomap/geb079.bt")
SQRT2 = np.sqrt(2.0)


def free_grid(w: int, h: int, res: float = 1.0) -> Grid2D:
    return Grid2D(np.zeros((h, w), np.uint8), res)


def test_construction_view_and_errors():
    g = Grid2D(np.full((3, 4), UNKNOWN, np.uint8), 0.5, origin=(-1.0, 2.0))
    assert g.shape == (3, 4) and g.width == 4 and g.height == 3
    g.data[1, 2] = OCCUPIED  # the view writes through
    assert g.count(OCCUPIED) == 1 and g.copy().data[1, 2] == OCCUPIED
    assert g.world_to_cell([[0.2, 2.6]]).tolist() == [[2, 1]]
    np.testing.assert_allclose(g.cell_to_world([[2, 1]]), [[0.25, 2.75]])
    with pytest.raises(ValueError, match="2-D"):
        Grid2D(np.zeros(5, np.uint8), 1.0)
    with pytest.raises(ValueError, match="dtype"):
        Grid2D(np.zeros((2, 2), np.float32), 1.0)
    with pytest.raises(ValueError, match="resolution"):
        Grid2D(np.zeros((2, 2), np.uint8), 0.0)
    with pytest.raises(ValueError, match="outside"):
        g.reachable((4, 0))
    with pytest.raises(ValueError, match="integer"):
        g.pairwise_distances(np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        g.pairwise_distances(np.zeros((2, 3), np.int32))
    with pytest.raises(FileNotFoundError):
        Grid2D.from_octree("/nonexistent/map.bt")


def test_inflation_7x7_exact():
    g = free_grid(7, 7, 0.5)
    g.data[3, 3] = OCCUPIED
    g.data[0, 6] = OCCUPIED  # (x=6, y=0)
    expected = np.array(
        [[0, 0, 0, 0, 1, 1, 1],
         [0, 0, 0, 1, 0, 1, 1],
         [0, 0, 1, 1, 1, 0, 1],
         [0, 1, 1, 1, 1, 1, 0],
         [0, 0, 1, 1, 1, 0, 0],
         [0, 0, 0, 1, 0, 0, 0],
         [0, 0, 0, 0, 0, 0, 0]], np.uint8)
    np.testing.assert_array_equal(g.inflate(1.0).data, expected)
    g.data[6, 0] = UNKNOWN
    assert g.inflate(1.0).data[6, 0] == UNKNOWN
    with_unknown = expected.copy()
    for x, y in [(0, 6), (1, 6), (2, 6), (0, 5), (1, 5), (0, 4)]:
        with_unknown[y, x] = OCCUPIED
    np.testing.assert_array_equal(g.inflate(1.0, unknown_as_occupied=True).data, with_unknown)


def test_reachability_wall():
    g = free_grid(7, 5)
    g.data[:, 3] = OCCUPIED
    mask = g.reachable((0, 0))
    assert mask.dtype == bool and mask.shape == (5, 7)
    assert mask.sum() == 15 and not mask[:, 4:].any()
    g.data[2, 3] = FREE
    assert g.reachable((0, 0)).sum() == 31


def test_dijkstra_exact_and_path():
    g = free_grid(5, 5)
    g.data[:4, 2] = OCCUPIED  # wall at x = 2, gap at y = 4
    d = g.distances((0, 0))
    assert d[0, 4] == pytest.approx(4 + 4 * SQRT2, abs=1e-12)
    assert d[2, 1] == pytest.approx(1 + SQRT2, abs=1e-12)
    assert np.isinf(d[0, 2])
    path = g.shortest_path((0, 0), (4, 0))
    assert path[0].tolist() == [0, 0] and path[-1].tolist() == [4, 0]
    steps = np.abs(np.diff(path, axis=0))
    assert steps.max() == 1 and steps.sum(axis=1).min() >= 1
    assert np.all(g.data[path[:, 1], path[:, 0]] == FREE)
    assert np.where(steps.sum(axis=1) == 2, SQRT2, 1.0).sum() == pytest.approx(4 + 4 * SQRT2)
    free = free_grid(8, 4)
    assert free.distances((0, 0))[2, 5] == pytest.approx(3 + 2 * SQRT2, abs=1e-12)
    cells = np.array([[0, 0], [4, 0], [1, 3]], np.int32)
    m = g.pairwise_distances(cells)
    np.testing.assert_array_equal(m, m.T)
    assert m[0, 1] == pytest.approx(4 + 4 * SQRT2) and np.all(np.diag(m) == 0)
    assert m[1, 2] == pytest.approx(g.distances((4, 0))[3, 1])
    g.data[4, 2] = OCCUPIED
    assert len(g.shortest_path((0, 0), (4, 0))) == 0


def test_bresenham_octants():
    base = np.array([[0, 0], [1, 0], [2, 1], [3, 1], [4, 2], [5, 2]])
    for sx in (1, -1):
        for sy in (1, -1):
            sign = np.array([sx, sy])
            np.testing.assert_array_equal(bresenham_line((0, 0), (5 * sx, 2 * sy)), base * sign)
            np.testing.assert_array_equal(bresenham_line((0, 0), (2 * sx, 5 * sy)),
                                          base[:, ::-1] * sign)
    assert bresenham_line((3, 4), (3, 4)).tolist() == [[3, 4]]
    assert bresenham_line((1, 1), (4, 4)).tolist() == [[1, 1], [2, 2], [3, 3], [4, 4]]


def test_circle_points():
    pts = circle_points(2, 45)
    assert pts.tolist() == [[-2, 0], [-2, -2], [0, -2], [1, -2], [2, 0], [1, 1], [0, 2], [-2, 1]]
    # Against Eq. 3.1-3.2 in numpy (same tolerance for exact lattice values).
    r, step = 37.5, 0.7
    theta = np.deg2rad(-180 + step * np.arange(int(np.ceil(360 / step - 1e-9))))
    ref = np.floor(np.stack([r * np.cos(theta), r * np.sin(theta)], 1) + 1e-9 * r).astype(int)
    _, first = np.unique(ref, axis=0, return_index=True)
    np.testing.assert_array_equal(circle_points(r, step), ref[np.sort(first)])
    b = circle_points(10, method="bresenham")
    s = {tuple(p) for p in b.tolist()}
    assert len(s) == len(b)
    assert all((-x, y) in s and (x, -y) in s and (y, x) in s for x, y in s)
    assert len(circle_points(2, method="bresenham")) == 12
    with pytest.raises(ValueError, match="method"):
        circle_points(3, method="spiral")


def test_ray_offsets_and_visited_cells():
    rays = RayOffsets(circle_points(3, 90))
    assert len(rays) == 4 and rays.starts.tolist() == [0, 4, 8, 12, 16]
    g = Grid2D(np.zeros((1, 7), np.uint8), 0.1)
    g.data[0, 5] = OCCUPIED
    assert g.visited_cells((2, 0), rays).tolist() == [0, 1, 2, 3, 4, 5]
    assert g.visited_cells((2, 0), rays, min_range=0.25).tolist() == [0, 1, 2, 3, 4, 5]
    assert g.visited_cells((2, 0), rays, min_range=0.35).tolist() == [0, 1, 2]
    # Behind a wall nothing is visited; the wall itself is.
    w = free_grid(11, 11, 0.1)
    w.data[:, 7] = OCCUPIED
    rays = RayOffsets.for_range(0.8, 0.1, step_deg=1.0)
    v = w.visited_cells((5, 5), rays)
    assert v.dtype == np.int64 and np.all(np.diff(v) > 0)
    assert (v % 11).max() == 7 and 5 * 11 + 7 in v
    batch = w.visited_cells_batch(np.array([[5, 5], [1, 9]]), rays)
    np.testing.assert_array_equal(batch[0], v)
    np.testing.assert_array_equal(batch[1], w.visited_cells((1, 9), rays))


@pytest.fixture(scope="module")
def geb079() -> Grid2D:
    if not GEB079.is_file():
        pytest.skip(f"real map {GEB079} is absent (the shared data folder is not mounted)")
    return Grid2D.from_octree(GEB079, 0.1, 0.9)


def test_real_map_projection(geb079: Grid2D):
    g = geb079
    assert g.resolution == pytest.approx(0.08)
    n = g.width * g.height
    free, occ = g.count(FREE), g.count(OCCUPIED)
    # A corridor building scanned at 0.08 m: mostly free floor band, walls and furniture
    # occupying a few thousand cells, a large unobserved outside.
    assert 0.2 * n < free < 0.7 * n and 0.05 * n < occ < 0.3 * n
    assert free + occ + g.count(UNKNOWN) == n
    floor = Grid2D.from_octree(GEB079, -0.15, -0.1)  # the floor layer itself: occupied
    assert floor.count(OCCUPIED) > 0.8 * (floor.count(FREE) + floor.count(OCCUPIED))
    # The origin is on voxel edges: cell centres are voxel centres.
    assert (g.origin[0] / g.resolution) == pytest.approx(round(g.origin[0] / g.resolution))


def test_real_map_dijkstra_not_shorter_than_straight(geb079: Grid2D):
    g = geb079.inflate(0.2)
    free = np.argwhere(g.data == FREE)  # (y, x)
    rng = np.random.default_rng(3)
    # The start with the largest reachable area of a few random free cells (rooms are small).
    start, reach = max(((c, g.reachable(c)) for c in free[rng.integers(len(free), size=10), ::-1]),
                       key=lambda cr: cr[1].sum())
    assert reach.sum() > 5000
    d = g.distances(start)
    ys, xs = np.nonzero(np.isfinite(d))
    np.testing.assert_array_equal(np.isfinite(d), reach)
    dx, dy = np.abs(xs - start[0]), np.abs(ys - start[1])
    assert np.all(d[ys, xs] >= np.hypot(dx, dy) - 1e-9)
    octile = np.maximum(dx, dy) + (SQRT2 - 1) * np.minimum(dx, dy)
    assert np.all(d[ys, xs] >= octile - 1e-9)
    far = np.argmax(np.where(np.isfinite(d), d, -1))
    goal = (far % g.width, far // g.width)
    path = g.shortest_path(start, goal)
    steps = np.abs(np.diff(path, axis=0)).sum(axis=1)
    assert np.where(steps == 2, SQRT2, 1.0).sum() == pytest.approx(d.flat[far])
    targets = np.array([start, goal, (xs[5], ys[5])], np.int32)
    m = g.pairwise_distances(targets)
    assert m[0, 1] == pytest.approx(d.flat[far]) and m[0, 2] == pytest.approx(d[ys[5], xs[5]])


def test_real_map_from_occupancy_map(geb079: Grid2D):
    maps = pytest.importorskip("ess.maps")
    try:
        occ = maps.OccupancyMap.read(GEB079)
    except Exception as exc:  # the lead's wrapper may still be in progress
        pytest.skip(f"ess.maps.OccupancyMap unavailable: {exc}")
    g = Grid2D.from_octree(occ, 0.1, 0.9)
    np.testing.assert_array_equal(g.data, geb079.data)
    assert g.origin == geb079.origin
