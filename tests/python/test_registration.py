"""ess.evaluation.registration: nearest distances and per-object ICP through the bindings."""

import math

import numpy as np
import pytest
from ess.evaluation.registration import align_objects, nearest_distances, pose_errors

LO, HI, PIVOT = np.array([2.4, 1.7, 0.0]), np.array([3.6, 2.3, 0.8]), np.array([3.0, 2.0, 0.0])


def box_surface(lo, hi, per_m2: float, rng: np.random.Generator) -> np.ndarray:
    """Uniform random points on the sides and top of a box standing on the floor."""
    d = hi - lo
    ex, ey, ez = np.diag(d)
    faces = [(lo, ex, ez), (lo + ey, ex, ez), (lo, ey, ez), (lo + ex, ey, ez), (lo + ez, ex, ey)]
    parts = []
    for corner, a, b in faces:
        n = int(per_m2 * np.linalg.norm(a) * np.linalg.norm(b))
        u, v = rng.random((2, n, 1))
        parts.append(corner + u * a + v * b)
    return np.concatenate(parts)


def floor(lo, hi, step: float) -> np.ndarray:
    x, y = np.meshgrid(np.arange(lo[0], hi[0], step), np.arange(lo[1], hi[1], step))
    return np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def moved(points, origin, t, rot):
    return (points - origin) @ rot.T + origin + t


# --- nearest_distances -------------------------------------------------------------------------

def test_nearest_distances_match_brute_force():
    rng = np.random.default_rng(3)
    cloud = rng.uniform(-4, 4, (2000, 3)).astype(np.float32)
    queries = rng.uniform(-8, 8, (500, 3))  # float64: converted
    d = nearest_distances(queries, cloud, threads=2)
    assert d.dtype == np.float32 and d.shape == (500,)
    q32 = queries.astype(np.float32).astype(np.float64)
    want = np.sqrt(((q32[:, None, :] - cloud[None].astype(np.float64)) ** 2).sum(-1)).min(1)
    np.testing.assert_allclose(d, want, rtol=1e-5, atol=1e-6)


def test_nearest_distances_edge_cases():
    q = np.array([[0, 0, 0], [np.nan, 0, 0], [1, 1, 1]], np.float32)
    empty = nearest_distances(q, np.zeros((0, 3), np.float32))
    assert np.isinf(empty[0]) and np.isnan(empty[1]) and np.isinf(empty[2])
    cloud = np.array([[np.inf, 0, 0], [0, 0, 2]], np.float32)  # the inf row is skipped
    d = nearest_distances(q, cloud)
    assert d[0] == pytest.approx(2.0) and np.isnan(d[1]) and d[2] == pytest.approx(math.sqrt(3))
    with pytest.raises(ValueError, match="queries"):
        nearest_distances(np.zeros((4, 2)), cloud)
    with pytest.raises(ValueError, match="cloud"):
        nearest_distances(q, np.zeros(3))


# --- align_objects -----------------------------------------------------------------------------

def test_align_objects_recovers_shift_and_yaw_beside_a_neighbour():
    rng = np.random.default_rng(7)
    shift = np.array([1.6, 0, 0])  # the neighbour stands 0.4 m beside, inside the crop
    ref0, ref1 = box_surface(LO, HI, 4000, rng), box_surface(LO + shift, HI + shift, 4000, rng)
    t, yaw = np.array([0.15, -0.1, 0.0]), math.radians(2.0)
    seen = np.concatenate([moved(box_surface(LO, HI, 4000, rng), PIVOT, t, rz(yaw)),
                           box_surface(LO + shift, HI + shift, 4000, rng),
                           floor([0, 0], [8, 4], 0.03)])
    seen[::1000] = np.nan  # dropped by the wrapper
    source = np.concatenate([ref0, ref1])
    res = align_objects(source, [0, len(ref0), len(source)], [PIVOT, PIVOT + shift], seen,
                        threads=2)
    assert res.converged.tolist() == [True, True]
    err = res.pose_errors()
    np.testing.assert_allclose(err[0, :3], t, atol=0.002)
    np.testing.assert_allclose(err[0, 3:], [0, 0, yaw], atol=math.radians(0.1))
    np.testing.assert_allclose(err[1], np.zeros(6), atol=0.002)
    assert np.all(res.fitness < 1e-4)
    # Every finite target point in object 0's grown box, counted by hand.
    lo = ref0.astype(np.float32).min(0) - 0.5
    hi = ref0.astype(np.float32).max(0) + 0.5
    s32 = seen.astype(np.float32)
    inside = np.all((s32 >= lo) & (s32 <= hi), axis=1)
    assert res.target_points[0] == inside.sum()


def test_align_objects_not_aligned_without_points():
    rng = np.random.default_rng(1)
    ref = box_surface(LO, HI, 300, rng)
    seen = np.concatenate([np.tile(PIVOT + [0, 0, 0.5], (10, 1)), np.full((50, 3), 30.0)])
    res = align_objects(ref, [0, 0, len(ref)], [PIVOT, PIVOT], seen)
    assert res.converged.tolist() == [False, False]
    assert res.target_points.tolist() == [0, 10]
    assert np.isnan(res.fitness).all()
    np.testing.assert_array_equal(res.transforms, np.tile(np.eye(4), (2, 1, 1)))
    assert res.transforms.shape == (2, 4, 4) and res.target_points.dtype == np.int64


def test_align_objects_bad_input():
    ref = box_surface(LO, HI, 100, np.random.default_rng(2))
    n = len(ref)
    with pytest.raises(ValueError, match="source"):
        align_objects(ref[:, :2], [0, n], [PIVOT], ref)
    with pytest.raises(ValueError, match="origins"):
        align_objects(ref, [0, n], [PIVOT, PIVOT], ref)
    with pytest.raises(ValueError, match="offsets"):
        align_objects(ref, [0.0, float(n)], [PIVOT], ref)
    with pytest.raises(ValueError, match="offsets"):
        align_objects(ref, [0, n - 1], [PIVOT], ref)
    with pytest.raises(ValueError, match="offsets"):
        align_objects(ref, [0, n, n - 5], [PIVOT, PIVOT], ref)
    bad = ref.copy()
    bad[4, 2] = np.nan
    with pytest.raises(ValueError, match="source point 4"):
        align_objects(bad, [0, n], [PIVOT], ref)
    with pytest.raises(ValueError, match="correspondence"):
        align_objects(ref, [0, n], [PIVOT], ref, schedule_m=[])


# --- pose_errors -------------------------------------------------------------------------------

def test_pose_errors_of_hand_built_rotations():
    angles = [(0.01, -0.02, 0.03), (0.3, 0.2, -2.5), (-1.0, 1.2, 3.0), (0.0, 0.0, math.pi / 2)]
    ms = []
    for roll, pitch, yaw in angles:
        m = np.eye(4)
        m[:3, :3] = rz(yaw) @ ry(pitch) @ rx(roll)
        m[:3, 3] = [roll, 2 * pitch, -yaw]  # any translation
        ms.append(m)
    err = pose_errors(np.array(ms))
    for (roll, pitch, yaw), row in zip(angles, err):
        np.testing.assert_allclose(row, [roll, 2 * pitch, -yaw, roll, pitch, yaw], atol=1e-12)
    # One transform alone, and a bare yaw: dyaw only.
    m = np.eye(4)
    m[:3, :3] = rz(math.radians(2))
    np.testing.assert_allclose(pose_errors(m), [[0, 0, 0, 0, 0, math.radians(2)]], atol=1e-15)
    with pytest.raises(ValueError, match="transforms"):
        pose_errors(np.zeros((2, 3, 4)))
