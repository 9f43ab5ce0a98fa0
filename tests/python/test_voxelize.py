"""ess._core.voxelize_triangles: hand counts, an independent clipping check, and speed."""

import time

import numpy as np
import pytest
from ess import _core
from ess.keys import KEY_OFFSET

KEY0 = KEY_OFFSET


def box_mesh(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    bits = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)])
    v = np.where(bits, hi, lo)
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 3, 7], [1, 7, 5]], np.int64)
    return v, f


def clip_intersects(tri: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Triangle ∩ box non-empty, by Sutherland–Hodgman clipping (independent of the SAT)."""
    poly = list(tri)
    for axis in range(3):
        for bound, sign in ((lo[axis], 1.0), (hi[axis], -1.0)):
            out = []
            for i, p in enumerate(poly):
                q = poly[(i + 1) % len(poly)]
                dp, dq = sign * (p[axis] - bound), sign * (q[axis] - bound)
                if dp >= 0:
                    out.append(p)
                if dp * dq < 0:
                    out.append(p + (q - p) * (dp / (dp - dq)))
            poly = out
            if not poly:
                return False
    return True


def test_unit_cube_surface_count():
    v, f = box_mesh([0, 0, 0], [1, 1, 1])
    keys = _core.voxelize_triangles(v, f, 0.25)
    assert keys.dtype == np.int32 and keys.shape == (98, 3)  # 5^3 - 3^3: faces at keys 0 and 4
    r = keys - KEY0
    assert r.min() == 0 and r.max() == 4 and np.all((r == 0).any(1) | (r == 4).any(1))
    assert len(np.unique(keys, axis=0)) == len(keys)
    v, f = box_mesh([0.05] * 3, [0.95] * 3)
    assert len(_core.voxelize_triangles(v, f, 0.25)) == 4**3 - 2**3


def test_triangle_on_voxel_face_belongs_above():
    v = np.array([[0.1, 0.1, 0.5], [0.8, 0.1, 0.5], [0.1, 0.8, 0.5]])
    keys = _core.voxelize_triangles(v, np.array([[0, 1, 2]]), 0.25)
    assert len(keys) == 10 and np.all(keys[:, 2] == KEY0 + 2)  # [0.5, 0.75), as floor(0.5/0.25)


def test_random_triangles_match_clipping():
    rng = np.random.default_rng(11)
    res = 0.1
    for _ in range(40):
        tri = rng.uniform(-0.7, 0.7, (3, 3))
        keys = _core.voxelize_triangles(tri, np.array([[0, 1, 2]]), res)
        got = {tuple(k) for k in (keys - KEY0).tolist()}
        lo, hi = np.floor(tri.min(0) / res).astype(int), np.floor(tri.max(0) / res).astype(int)
        want = set()
        for k in np.ndindex(*(hi - lo + 1)):
            k = np.asarray(k) + lo
            if clip_intersects(tri, k * res, (k + 1) * res):
                want.add(tuple(k.tolist()))
        assert got == want


def test_large_tilted_triangle_near_plane_and_connected():
    res = 0.1
    v = np.array([[0.03, 0.07, 0.11], [9.1, 0.5, 3.3], [2.2, 8.7, 6.4]])
    keys = _core.voxelize_triangles(v, np.array([[0, 1, 2]]), res)
    n = np.cross(v[1] - v[0], v[2] - v[0])
    n /= np.linalg.norm(n)
    centres = (keys - KEY0 + 0.5) * res
    assert np.abs((centres - v[0]) @ n).max() <= np.sqrt(3) / 2 * res + 1e-12
    s = {tuple(k) for k in keys.tolist()}
    seen, stack = {next(iter(s))}, [next(iter(s))]
    while stack:
        x, y, z = stack.pop()
        for d in np.ndindex(3, 3, 3):
            q = (x + d[0] - 1, y + d[1] - 1, z + d[2] - 1)
            if q in s and q not in seen:
                seen.add(q)
                stack.append(q)
    assert len(seen) == len(s)


def test_bad_input_raises_value_error():
    v = np.zeros((3, 3))
    with pytest.raises(ValueError, match="out of"):
        _core.voxelize_triangles(v, np.array([[0, 1, 3]]), 0.1)
    with pytest.raises(ValueError, match="resolution"):
        _core.voxelize_triangles(v, np.array([[0, 1, 2]]), -1.0)
    with pytest.raises(ValueError, match="range"):
        _core.voxelize_triangles(np.full((3, 3), 1e5), np.array([[0, 1, 2]]), 0.1)
    with pytest.raises(TypeError):
        _core.voxelize_triangles(np.zeros((3, 2)), np.array([[0, 1, 2]]), 0.1)


def hall_mesh(n_boxes: int, seed: int = 0):
    """Floor, walls and roof of a 50 x 34 x 10 m hall plus rotated boxes: 12 n_boxes + 12
    triangles, most of them small as in object meshes."""
    rng = np.random.default_rng(seed)
    verts, faces = [], []
    hall_v, hall_f = box_mesh([0, 0, 0], [50, 34, 10])
    verts.append(hall_v)
    faces.append(hall_f)
    unit_v, unit_f = box_mesh([-0.5] * 3, [0.5] * 3)
    for i in range(n_boxes):
        size = rng.uniform(0.05, 1.5, 3)
        yaw, pitch = rng.uniform(0, np.pi, 2)
        cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
        rot = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]]) @ np.array(
            [[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
        centre = rng.uniform([1, 1, 0.5], [49, 33, 9])
        verts.append((unit_v * size) @ rot.T + centre)
        faces.append(unit_f + 8 * (i + 1))
    return np.concatenate(verts), np.concatenate(faces)


def test_speed_hall_sized_mesh():
    v, f = hall_mesh(25000)
    assert len(f) == 300012
    t = time.perf_counter()
    keys = _core.voxelize_triangles(v, f, 0.1)
    elapsed = time.perf_counter() - t
    assert len(keys) > 2 * 50 * 34 * 100  # at least floor and roof
    assert elapsed < 20.0, f"voxelizing 300k triangles took {elapsed:.1f} s (target < 10 s)"
