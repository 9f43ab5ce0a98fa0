"""The reverse TLS scan through the C++ selection equals the numpy formula it replaced: the
same points in the same order, the same ids, and the same random stream left behind."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from ess.config import load_config
from ess.planning.visibility import tls_visibility
from ess.sim import GroundTruth, TlsModel, TlsScan
from ess.sim import tls as tls_mod
from ess.sim.lidar import measure

CFG = load_config()


def reverse_numpy(model: TlsModel, world: GroundTruth, o: np.ndarray, rng) -> TlsScan:
    """TlsModel._reverse as it was before the core did the selection (the reference)."""
    cfg = model.config
    nadir = 90.0 + cfg.v_min_deg if cfg.v_min_deg > -90.0 else 0.0
    visible = tls_visibility(world.dense, o[None], world.voxel_centres, cfg.min_range_m,
                             cfg.max_range_m, nadir, progress=False)[0]
    seen = np.zeros(len(world.voxel_centres) + 1, bool)
    seen[visible] = True
    sel = np.flatnonzero(seen[world.reference_voxels])
    d = world.reference_points[sel].astype(np.float64) - o
    r = np.linalg.norm(d, axis=1)
    el = np.degrees(np.arcsin(np.clip(d[:, 2] / np.maximum(r, 1e-12), -1.0, 1.0)))
    ok = ((r >= cfg.min_range_m) & (r <= cfg.max_range_m)
          & (el >= cfg.v_min_deg) & (el <= cfg.v_max_deg))
    sel, d, r = sel[ok], d[ok], r[ok]
    draw = rng if rng is not None else np.random.default_rng(0)
    keep = draw.random(len(r)) < model.density_at(r) / world.reference_density
    sel, d, r = sel[keep], d[keep], r[keep]
    if rng is None:
        points, kept = o + d, slice(None)
    else:
        points, kept = measure(o, d / r[:, None], r, cfg, rng)
    return TlsScan(points, world.reference_ids[sel[kept]].astype(np.int32))


@pytest.fixture(scope="module")
def hall(small_world):
    return GroundTruth.load(small_world)


# Thinned (0.2°: fewer points than the reference holds beyond ~3 m) and not (the BLK360's
# 0.05° against a 50 points/m² reference: every visible point is returned).
@pytest.mark.parametrize("step", [0.2, CFG.tls.h_step_deg])
@pytest.mark.parametrize("sp", [(1.5, 1.5), (8.0, 3.2, 2.5), (13.7, 8.1)])
def test_core_selection_equals_the_numpy_formula(hall, step, sp):
    model = TlsModel(dataclasses.replace(CFG.tls, h_step_deg=step, v_step_deg=step))
    o = model.origin(hall, sp)
    for seed in (None, 11):
        a_rng = None if seed is None else np.random.default_rng(seed)
        b_rng = None if seed is None else np.random.default_rng(seed)
        got, want = model.scan(hall, sp, a_rng), reverse_numpy(model, hall, o, b_rng)
        assert len(want.points) > 1000
        np.testing.assert_array_equal(got.points, want.points)
        np.testing.assert_array_equal(got.object_ids, want.object_ids)
        if seed is not None:  # the mission's stream goes on from the same state
            assert a_rng.random() == b_rng.random()


def test_borderline_elevations_are_decided_by_the_numpy_formula(hall, monkeypatch):
    """With a 3° margin, thousands of points are 'borderline' and decided in Python: the
    result is still the formula's (and the window's edges really cut)."""
    model = TlsModel(dataclasses.replace(CFG.tls, h_step_deg=0.2, v_step_deg=0.2,
                                         v_min_deg=-30.0, v_max_deg=20.0))
    o = model.origin(hall, (6.5, 2.5))
    visible = tls_visibility(hall.dense, o[None], hall.voxel_centres, model.config.min_range_m,
                             model.config.max_range_m, 60.0, progress=False)[0]
    from ess import _core

    _, _, border = _core._tls_candidates(
        hall.reference_points, hall.reference_voxels, visible, len(hall.voxel_centres), o,
        model.config.min_range_m, model.config.max_range_m, -30.0, 20.0, margin_deg=3.0)
    assert len(border) > 1000
    real = _core._tls_candidates

    def wide(*args, **kw):
        return real(*args, **{**kw, "margin_deg": 3.0})

    monkeypatch.setattr(_core, "_tls_candidates", wide)
    got = model.scan(hall, (6.5, 2.5), np.random.default_rng(3))
    want = reverse_numpy(model, hall, o, np.random.default_rng(3))
    np.testing.assert_array_equal(got.points, want.points)
    el = tls_mod.elevation_deg(got.points - o, np.linalg.norm(got.points - o, axis=1))
    assert el.min() > -30.5 and el.max() < 20.5  # range noise moves points a little


def test_float64_reference_in_memory(hall):
    """A world built in memory may hold float64 points: read as they are, no copy to float32."""
    pts = hall.reference_points.astype(np.float64)
    world = GroundTruth.from_map(hall.occupancy, hall.floor_z, hall.start_xy,
                                 reference=(pts, np.asarray(hall.reference_ids)),
                                 reference_density=50.0)
    model = TlsModel(dataclasses.replace(CFG.tls, h_step_deg=0.2, v_step_deg=0.2))
    o = model.origin(world, (5.0, 5.0))
    got = model.scan(world, (5.0, 5.0), np.random.default_rng(4))
    want = reverse_numpy(model, world, o, np.random.default_rng(4))
    np.testing.assert_array_equal(got.points, want.points)
    assert len(got.points) > 1000
