"""ess.sim sensors: LiDAR and TLS models on generated rooms and the sample hall, clouds."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from ess.config import load_config
from ess.errors import InputError
from ess.keys import KEY_OFFSET
from ess.maps import OccupancyMap
from ess.sim import NO_OBJECT, CloudWriter, GroundTruth, LidarModel, TlsModel, downsample
from ess.sim.lidar import range_sigma
from ess.world.build import build_world
from ess.world.reference import read_ply

ROOT = Path(__file__).resolve().parents[2]
RES = 0.1
ROOM = np.array([6.0, 4.0, 3.0])  # interior of the box room, from (0, 0, 0)
CFG = load_config()


def box_keys(lo, hi, res: float = RES) -> np.ndarray:
    """OctoMap keys of the voxels filling [lo, hi) (voxel-aligned corners)."""
    a = np.round(np.asarray(lo) / res).astype(int)
    b = np.round(np.asarray(hi) / res).astype(int)
    g = np.meshgrid(*(np.arange(a[i], b[i]) for i in range(3)), indexing="ij")
    return np.stack([x.ravel() for x in g], axis=1) + KEY_OFFSET


def room_map(extra=()) -> OccupancyMap:
    """One voxel thick shell around [0, ROOM), plus extra (lo, hi) boxes."""
    t, (sx, sy, sz) = RES, ROOM
    boxes = [((-t, -t, -t), (sx + t, sy + t, 0)), ((-t, -t, sz), (sx + t, sy + t, sz + t)),
             ((-t, -t, 0), (0, sy + t, sz)), ((sx, -t, 0), (sx + t, sy + t, sz)),  # x walls
             ((0, -t, 0), (sx, 0, sz)), ((0, sy, 0), (sx, sy + t, sz)),  # y walls
             *extra]
    m = OccupancyMap(RES)
    m.set_occupied_keys(np.concatenate([box_keys(lo, hi) for lo, hi in boxes]).astype(np.int32))
    return m


def sample_box_faces(lo, hi, density: float, rng, obj: int, inward: bool):
    """Uniform points on the six faces of the box [lo, hi] (inward: the room's inner faces)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    pts = []  # a point on a voxel face belongs to the voxel above: nudge it into the surface
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        area = (hi[u] - lo[u]) * (hi[v] - lo[v])
        for value in (lo[axis], hi[axis]):
            n = rng.poisson(area * density)
            p = np.empty((n, 3))
            p[:, u] = rng.uniform(lo[u], hi[u], n)
            p[:, v] = rng.uniform(lo[v], hi[v], n)
            p[:, axis] = value + (1e-4 if (value == hi[axis]) == inward else -1e-4)
            pts.append(p)
    return np.concatenate(pts), np.full(sum(map(len, pts)), obj, np.int32)


def range_error(points, o) -> tuple[np.ndarray, np.ndarray]:
    """(measured range, measured − true range to the room's inner faces) of each point."""
    r = np.linalg.norm(points - o, axis=1)
    u = (points - o) / r[:, None]
    with np.errstate(divide="ignore"):
        t = np.where(u > 0, (ROOM - o) / u, np.where(u < 0, -o / u, np.inf))
    return r, r - t.min(axis=1)


@pytest.fixture(scope="module")
def room():
    return GroundTruth.from_map(room_map(), 0.0, (1.0, 1.0))


# --- LiDAR ---------------------------------------------------------------------------------
def test_lidar_direction_count():
    lidar = LidarModel(CFG.lidar)
    assert lidar.n_rays == 1800 * 129  # 0.2° azimuths × elevations −45…+44.6° by 0.7°
    assert lidar.n_rays == pytest.approx((360 / 0.2) * (90 / 0.7 + 1), rel=0.01)
    norms = np.linalg.norm(lidar.directions, axis=1)
    np.testing.assert_allclose(norms, 1.0, atol=1e-12)
    el = np.degrees(np.arcsin(lidar.directions[:, 2]))
    assert el.min() == pytest.approx(-45.0) and el.max() <= 45.0 + 1e-9


def test_lidar_ranges_match_the_room(room):
    lidar = LidarModel(CFG.lidar)
    pose = (2.3, 1.7, 0.4)
    exact, origin = lidar.scan(room, pose)  # no rng: no noise
    np.testing.assert_allclose(origin, [2.3, 1.7, CFG.lidar.height_m])
    assert len(exact) == lidar.n_rays  # a closed room: every ray returns
    assert np.abs(range_error(exact, origin)[1]).max() < 1e-6
    r, err = range_error(lidar.scan(room, pose, np.random.default_rng(1)).points, origin)
    z = err / range_sigma(CFG.lidar, r)
    assert abs(z.mean()) < 0.02 and z.std() == pytest.approx(1.0, rel=0.05)
    assert np.abs(z).max() < 6
    # the world frame: yaw turns the scan, points stay on the same walls
    turned, _ = lidar.scan(room, (2.3, 1.7, 1.2))
    assert np.abs(range_error(turned, origin)[1]).max() < 1e-6


def test_lidar_reported_pose_moves_the_cloud(room):
    lidar = LidarModel(CFG.lidar)
    true, o = lidar.scan(room, (2.3, 1.7, 0.4))
    believed, o2 = lidar.scan(room, (2.3, 1.7, 0.4), reported_pose=(2.4, 1.6, 0.4 + np.pi / 2))
    np.testing.assert_allclose(o2, [2.4, 1.6, o[2]])
    d = true - o
    np.testing.assert_allclose(believed - o2, np.c_[-d[:, 1], d[:, 0], d[:, 2]], atol=1e-9)


def test_lidar_range_window(room):
    pillar = ((2.6, 1.6, 0.0), (2.8, 1.8, 3.0))  # 0.3–0.5 m from the sensor: under 1 m
    world = GroundTruth.from_map(room_map([pillar]), 0.0, (1.0, 1.0))
    cfg = dataclasses.replace(CFG.lidar, min_range_m=1.0, max_range_m=3.0)
    lidar = LidarModel(cfg)
    pts, o = lidar.scan(world, (2.2, 1.7, 0.0), np.random.default_rng(2))
    r = np.linalg.norm(pts - o, axis=1)
    assert r.min() >= 1.0 and r.max() <= 3.0
    assert 0.2 * lidar.n_rays < len(pts) < 0.9 * lidar.n_rays  # far walls and pillar dropped
    behind = (pts[:, 0] > 2.8) & (np.abs(pts[:, 1] - 1.7) < 0.05) & (np.abs(pts[:, 2] - 0.7) < 0.2)
    assert not behind.any()  # the pillar hides what lies behind it


def test_downsample_one_point_per_voxel():
    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 2, (20000, 3))
    pts[:5] = np.nan
    for method in ("centroid", "first"):
        out = downsample(pts, 0.25, method)
        keys = np.floor(out / 0.25).astype(int)
        assert len(np.unique(keys, axis=0)) == len(out) == 8**3
    out, idx = downsample(pts, 0.25, "first", return_index=True)
    np.testing.assert_array_equal(out, pts[idx])
    cents = downsample(pts, 0.25)
    finite = pts[5:]
    cell = (np.floor(finite / 0.25) == [0, 0, 0]).all(axis=1)
    home = (np.floor(cents / 0.25) == [0, 0, 0]).all(axis=1)
    np.testing.assert_allclose(cents[home][0], finite[cell].mean(axis=0))


# --- TLS -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def wall():
    """A 40 × 6 m wall at x = 10 seen from (0, 0, 1.5), sampled at 2000 points/m²."""
    rng = np.random.default_rng(4)
    m = OccupancyMap(RES)
    m.set_occupied_keys(box_keys((10.0, -20.0, 0.0), (10.1, 20.0, 6.0)).astype(np.int32))
    n = rng.poisson(240 * 2000)
    pts = np.c_[np.full(n, 10.05), rng.uniform(-20, 20, n), rng.uniform(0, 6, n)]
    return GroundTruth.from_map(m, 0.0, (0.0, 0.0), reference=(pts.astype(np.float32),
                                                         np.full(n, 7, np.int32)))


def test_tls_reverse_points_are_reference_points(wall):
    tls = TlsModel(dataclasses.replace(CFG.tls, h_step_deg=0.5, v_step_deg=0.5))
    scan = tls.scan(wall, (0.0, 0.0, 1.5))  # no noise
    assert len(scan.points) > 1000
    ref = {tuple(p) for p in wall.reference_points.astype(np.float64)}
    assert all(tuple(p) in ref for p in scan.points)
    assert (scan.object_ids == 7).all()
    noisy = tls.scan(wall, (0.0, 0.0, 1.5), np.random.default_rng(5))
    assert np.abs(noisy.points[:, 0] - 10.05).max() < 6 * CFG.tls.range_noise_m
    assert wall.reference_density == pytest.approx(2000, rel=0.03)  # estimated, not given


def test_tls_reverse_density_falls_as_range_squared(wall):
    tls = TlsModel(dataclasses.replace(CFG.tls, h_step_deg=0.5, v_step_deg=0.5))
    sp = np.array([0.0, 0.0, 1.5])
    scan = tls.scan(wall, sp, np.random.default_rng(6))
    r_ref = np.linalg.norm(wall.reference_points - sp, axis=1)
    r_pts = np.linalg.norm(scan.points - sp, axis=1)
    edges = np.array([10.5, 11.5, 13, 15, 17, 19])
    ref_n, _ = np.histogram(r_ref, edges)  # reference points measure the wall's area per bin
    got_n, _ = np.histogram(r_pts, edges)
    density = got_n / ref_n * 2000.0
    mid = 0.5 * (edges[1:] + edges[:-1])
    expected = tls.density_at(mid)
    assert (expected < 2000).all()  # the thinning regime, not the reference's ceiling
    np.testing.assert_allclose(density, expected, rtol=0.3)
    slope = np.polyfit(np.log(mid), np.log(density), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.3)


def test_tls_exact_and_reverse_see_the_same_voxels():
    rng = np.random.default_rng(7)
    box = ((3.0, 1.5, 0.0), (4.0, 2.5, 1.2))
    shell = sample_box_faces((0, 0, 0), ROOM, 2000, rng, -1, inward=True)
    inner = sample_box_faces(*box, 2000, rng, 0, inward=False)
    world = GroundTruth.from_map(room_map([box]), 0.0, (1.0, 1.0), reference=(
        np.concatenate([shell[0], inner[0]]).astype(np.float32), np.r_[shell[1], inner[1]]))
    cfg = dataclasses.replace(CFG.tls, h_step_deg=0.2, v_step_deg=0.2)
    sp = (1.2, 1.1, 1.0)

    def voxels(model):
        pts = model.scan(world, sp).points
        u = (pts - sp) / np.linalg.norm(pts - sp, axis=1)[:, None]
        idx = world.voxel_index(pts + 1e-6 * u)  # exact points lie on the voxel's entry face
        assert (idx >= 0).all()
        return set(idx.tolist())

    exact, reverse = voxels(TlsModel(cfg, "exact")), voxels(TlsModel(cfg, "reverse"))
    assert len(exact & reverse) / len(exact | reverse) > 0.95
    assert 0.95 < len(reverse) / len(exact) < 1.05
    ids = TlsModel(cfg, "exact").scan(world, sp).object_ids
    assert set(np.unique(ids)) <= {-1, 0, NO_OBJECT} and (ids == 0).sum() > 0


# --- the sample hall -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def hall(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "hall"
    build_world(ROOT / "config" / "worlds" / "factory_hall.csv", out, density=50, progress=False)
    return GroundTruth.load(out)


def test_world_load_rejects_other_folders(tmp_path):
    with pytest.raises(InputError, match="not a world folder"):
        GroundTruth.load(tmp_path)
    with pytest.raises(InputError):
        GroundTruth.load(tmp_path / "absent")


def test_sensors_on_the_sample_hall(hall):
    assert hall.reference_density == pytest.approx(50, rel=0.05)
    sp = (36.45, 20.15)
    pts, o = LidarModel(CFG.lidar).scan(hall, (*sp, 0.0), np.random.default_rng(8))
    r = np.linalg.norm(pts - o, axis=1)
    assert len(pts) > 0.9 * LidarModel(CFG.lidar).n_rays
    assert r.min() >= CFG.lidar.min_range_m and r.max() <= CFG.lidar.max_range_m
    cfg = dataclasses.replace(CFG.tls, h_step_deg=0.5, v_step_deg=0.5)
    rev = TlsModel(cfg).scan(hall, sp, np.random.default_rng(9))
    r = np.linalg.norm(rev.points - TlsModel(cfg).origin(hall, sp), axis=1)
    assert len(rev.points) > 10000 and r.min() >= cfg.min_range_m and r.max() <= cfg.max_range_m
    assert set(np.unique(rev.object_ids)) <= set(np.unique(hall.reference_ids))
    assert (rev.object_ids >= 0).any()  # objects, not only the shell


def test_ply_writer_appends_and_finalises_atomically(tmp_path):
    path = tmp_path / "tls.ply"
    path.write_bytes(b"old")
    rng = np.random.default_rng(10)
    a, b = rng.uniform(-5, 50, (1000, 3)), rng.uniform(-5, 50, (10, 3))
    b[3] = np.nan
    with CloudWriter(path) as w:
        assert w.append(a, np.arange(1000)) == 1000
        w.flush()
        pts, ids = read_ply(w.partial_path)  # complete after every flush
        assert len(pts) == 1000 and path.read_bytes() == b"old"
        assert w.append(b) == 9  # the NaN row is dropped
    pts, ids = read_ply(path)
    np.testing.assert_allclose(pts, np.r_[a, np.delete(b, 3, 0)].astype(np.float32))
    assert (ids[:1000] == np.arange(1000)).all() and (ids[1000:] == NO_OBJECT).all()
    with pytest.raises(RuntimeError), CloudWriter(path) as w:
        w.append(a)
        raise RuntimeError("crash")
    assert len(read_ply(path)[0]) == 1009  # the old cloud survives an aborted write
    assert not list(tmp_path.glob(".*partial"))


# --- where rays meet the surface -----------------------------------------------------------
def tilted_wall(rng) -> GroundTruth:
    """A wall x = 4 + 0.35 y (cutting through voxels at a slant), 6 m high, with its
    voxels and a dense reference cloud on the plane."""
    n = 400_000
    y, z = rng.uniform(-3, 3, n), rng.uniform(0, 6, n)
    pts = np.c_[4.0 + 0.35 * y, y, z]
    m = OccupancyMap(RES)
    m.set_occupied(pts)
    return GroundTruth.from_map(m, 0.0, (0.0, 0.0), reference=(pts.astype(np.float32),
                                                         np.full(n, 3, np.int32)))


def signed_distance(points) -> np.ndarray:
    """To the tilted wall, negative on the sensor's side."""
    return (points[:, 0] - 4.0 - 0.35 * points[:, 1]) / np.hypot(1.0, 0.35)


def test_lidar_points_lie_on_the_surface_not_on_voxel_faces():
    world = tilted_wall(np.random.default_rng(8))
    lidar = LidarModel(CFG.lidar)
    pts, origin = lidar.scan(world, (0.0, 0.0, 0.0))  # no noise
    on_wall = np.abs(pts[:, 1]) < 2.5
    d = signed_distance(pts[on_wall])
    assert on_wall.sum() > 5000
    assert np.percentile(np.abs(d), 95) < 0.005  # on the plane, to the fit's precision
    # Where rays enter the voxels instead, the points sit up to a voxel in front of it.
    centres = world.voxel_centres[world.voxel_index(pts[on_wall])]
    dirs = (pts[on_wall] - origin) / np.linalg.norm(pts[on_wall] - origin, axis=1)[:, None]
    from ess.sim.lidar import chord_ranges
    entry = origin + dirs * chord_ranges(origin, dirs, centres, RES)[0][:, None]
    assert signed_distance(entry).mean() < -0.02
    # With noise the points scatter about the plane, not about the voxel faces.
    noisy, _ = lidar.scan(world, (0.0, 0.0, 0.0), np.random.default_rng(9))
    dn = signed_distance(noisy[np.abs(noisy[:, 1]) < 2.5])
    assert abs(dn.mean()) < 0.003


def test_surfels_need_enough_points_and_fall_back_to_the_entry_face():
    from ess.sim.lidar import surface_hits
    from ess.sim.surfels import MIN_POINTS, fit_surfels

    few = np.array([[0.03, 0.05, 0.05], [0.07, 0.05, 0.05]])[: MIN_POINTS - 1]
    plane = np.full((8, 3), [0.15, 1.05, 0.05])
    plane[:, 1] += np.linspace(-0.04, 0.04, 8)  # a line in y ...
    plane[:, 2] += np.tile([-0.03, 0.03], 4)  # ... and z: the plane x = 0.15
    voxel = np.r_[np.zeros(len(few), int), np.ones(8, int)]  # voxel 2 holds no point
    centroid, normal = fit_surfels(np.vstack([few, plane]), voxel, 3)
    assert np.isnan(normal[0]).all() and np.isnan(centroid[2]).all()
    np.testing.assert_allclose(centroid[0], few.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(np.abs(normal[1]), [1.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(centroid[1], [0.15, 1.05, 0.05], atol=1e-9)
    # The same voxels in a world: rays along +x from x = -1 end level with the few points'
    # centroid, on the plane, and on the entry face of the voxel without points.
    m = OccupancyMap(RES)
    empty = np.array([[0.15, 2.05, 0.05]])
    m.set_occupied(np.vstack([few, plane, empty]))
    pts = np.vstack([few, plane]).astype(np.float32)
    world = GroundTruth.from_map(m, -5.0, (0.0, 0.0), reference=(pts, np.zeros(len(pts), np.int32)))
    ranges = []
    for y in (0.05, 1.05, 2.05):
        hit, r, _ = surface_hits(world, np.array([-1.0, y, 0.05]), np.array([[1.0, 0.0, 0.0]]),
                                 10.0)
        assert list(hit) == [0]
        ranges.append(r[0])
    np.testing.assert_allclose(ranges, [1.05, 1.15, 1.1], atol=1e-4)


def test_lidar_turns_are_numpys_arithmetic_bit_for_bit():
    """The C++ turns (ess._core._rotate_yaw, _reframe) give the numpy formulas' exact values:
    a mission's clouds, and so its maps and scan positions, stay as they were."""
    from ess.sim.lidar import _rotate, reframe

    rng = np.random.default_rng(8)
    v = rng.normal(0.0, 20.0, (5000, 3))
    for yaw in (0.0, 1.234, -2.9, np.pi):
        c, s = np.cos(yaw), np.sin(yaw)
        numpy_turn = np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]], 1)
        assert np.array_equal(_rotate(v, yaw), numpy_turn)
    o, n = np.array([3.2, -1.1, 0.4]), np.array([3.25, -1.0, 0.4])

    def numpy_rotate(p, yaw):
        c, s = np.cos(yaw), np.sin(yaw)
        return np.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1], p[:, 2]], 1)

    expected = numpy_rotate(numpy_rotate(v - o, -0.7), 0.71) + n
    got = reframe(v, o, 0.7, n, 0.71)
    assert np.array_equal(got, expected)
    back = reframe(got, n, 0.71, o, 0.7)
    np.testing.assert_allclose(back, v, atol=1e-12)
    assert reframe(np.zeros((0, 3)), o, 0.7, n, 0.71).shape == (0, 3)


def test_lidar_points_are_numpys_arithmetic_bit_for_bit():
    """measure's C++ points (ess._core._ray_points): numpy's o + d·r over the ranges in the
    window, with and without the row indirection; NaN and out-of-window ranges are dropped."""
    from ess.config import load_config
    from ess.sim.lidar import measure

    cfg = load_config().lidar
    rng = np.random.default_rng(9)
    d = rng.normal(size=(3000, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    o = np.array([12.3, -4.5, 0.6])
    rows = np.sort(rng.choice(3000, 1200, replace=False))
    r = rng.uniform(0.0, 1.2 * cfg.max_range_m, len(rows))
    r[::97] = np.nan
    keep = (r >= cfg.min_range_m) & (r <= cfg.max_range_m)
    got, mask = measure(o, d, r, cfg, None, rows=rows)
    assert np.array_equal(mask, keep) and 0 < keep.sum() < len(r)
    assert np.array_equal(got, o + d[rows][keep] * r[keep, None])
    same, _ = measure(o, d[rows], r, cfg, None)
    assert np.array_equal(same, got)
    noisy_a, _ = measure(o, d, r, cfg, np.random.default_rng(1), rows=rows)
    noisy_b, _ = measure(o, d[rows], r, cfg, np.random.default_rng(1))
    assert np.array_equal(noisy_a, noisy_b) and not np.array_equal(noisy_a, got)
    with pytest.raises(IndexError):
        measure(o, d, r, cfg, None, rows=rows + 5000)
