"""The terrestrial laser scanner (Leica BLK360, §2.2.2) in the ground truth, two ways.

'exact': every ray of the scanner's angular grid (360° × v_min…v_max at h_step × v_step) is
cast in the truth's dense grid as for the LiDAR; a point is where its ray enters the first
occupied voxel, plus range noise. Its points lie on voxel faces, so their detail is the
model's resolution (0.1 m), and at the BLK360's 0.05° a scan is 7200 × 3001 ≈ 2.2·10^7 rays.

'reverse' (the default): the reference points (the true surfaces, sampled at the world's
density ρ_ref) in the voxels that the reverse visibility of the PK phase (tls_visibility: the
line from the SP to an exposed face of the voxel is free) finds visible, inside the scanner's
range and elevation window, thinned to the density the angular step gives at range r: a
point is kept with probability min(1, 1 / (ρ_ref · r² · α_h · α_v)), then range noise along
its ray. Why the default: it sees the same voxels as the exact mode (tests: within a few %)
but yields points ON the true surfaces, which the density and per-object ICP evaluations need
(voxel-face points would put a 5 cm floor under every pose error), and it is far cheaper.
Measured on the sample hall (50 × 34 m, 0.1 m voxels, 1.26·10^6 occupied, 400 reference
points/m², 2 cores, its 15 PK SPs): reverse 0.76 s median (0.5–1.1 s; once per world 1.2 s
to index the reference cloud), ≈ 6.7·10^5 points; exact at 0.05° 11 s median (10–15 s),
2.2·10^7 points (0.5 GB as float64), which every later stage (map insertion, tls.ply,
evaluation) then has to carry; exact at 0.11° (4.5·10^6 rays) 2.2 s.
Not modelled by 'reverse': the density loss at grazing incidence and the denser rows near the
zenith of a real rotating head (the exact mode has both). Where ρ_ref is lower than the
scanner's density, ρ_ref is the ceiling: the demo hall's 400 points/m² is reached by the
BLK360 at 0.05° out to ≈ 57 m, so there almost every reference point in view is returned.
The TLS is taken to turn a full 360° (h_fov is not applied in 'reverse').

How 'reverse' is computed: at the thesis' 1 point/cm² the sample hall holds 8·10^7 reference
points and a scan keeps 6–8·10^6 of them, so the per-point work runs in the C++ core in three
passes (reverse_candidates: visible voxel, range and elevation window; _tls_thin; _tls_points:
noisy points and ids), each in numpy's own arithmetic, while every random draw stays numpy's
(random(M) for the thinning, then standard_normal in lidar.noisy_ranges): a scan, and with it
the mission's random stream, is the one the numpy formula gave (tests/python/test_tls_select.py
keeps that formula and compares). benchmarks/bench_tls.py measures both.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ess.config import ScannerConfig
from ess.planning.visibility import tls_visibility
from ess.sim.clouds import NO_OBJECT
from ess.sim.lidar import azimuths, directions, elevations, measure, noisy_ranges, surface_hits

if TYPE_CHECKING:
    from ess.sim.ground_truth import GroundTruth

MODES = ("reverse", "exact")
EXACT_CHUNK_RAYS = 1_000_000  # rays per cast in exact mode: bounds the temporaries (~100 MB)


class TlsScan(NamedTuple):
    points: np.ndarray  # (N,3) float64, world frame
    object_ids: np.ndarray  # (N,) int32: reference ids (exact: the voxel's majority id)


def elevation_deg(d: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Elevation in degrees of the offsets d (N,3) of range r (N,) (the formula the core's
    selection reproduces, and decides its borderline points with)."""
    return np.degrees(np.arcsin(np.clip(d[:, 2] / np.maximum(r, 1e-12), -1.0, 1.0)))


def _reference_arrays(world: GroundTruth) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points, object ids, voxel of each point) in the dtypes the core reads in place:
    float32 or float64, int32, int32 (a world in memory may hold others; they are copied)."""
    points, ids, voxels = world.reference_points, world.reference_ids, world.reference_voxels
    if points.dtype not in (np.float32, np.float64):
        points = points.astype(np.float64)
    return points, ids.astype(np.int32, copy=False), voxels.astype(np.int32, copy=False)


def reverse_candidates(world: GroundTruth, o: np.ndarray, visible: np.ndarray,
                       cfg: ScannerConfig, threads: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(indices (M,) int64 ascending, ranges (M,) float64) of the reference points in the
    visible voxels within the range and elevation window seen from o, before thinning.

    The C++ core makes one pass over the reference (its float32 points read in place) in
    numpy's arithmetic; the rare points within 1e-9° of an elevation edge are decided here,
    by elevation_deg itself, so the selection is the numpy formula's exactly."""
    from ess import _core

    points, _, voxels = _reference_arrays(world)
    sel, r, border = _core._tls_candidates(
        points, voxels, np.asarray(visible, np.int64), len(world.voxel_centres),
        np.asarray(o, np.float64), cfg.min_range_m, cfg.max_range_m, cfg.v_min_deg,
        cfg.v_max_deg, threads=threads)
    if len(border):
        d = points[sel[border]].astype(np.float64) - o
        el = elevation_deg(d, r[border])
        out = border[(el < cfg.v_min_deg) | (el > cfg.v_max_deg)]
        if len(out):
            sel, r = np.delete(sel, out), np.delete(r, out)
    return sel, r


class TlsModel:
    """The TLS of a ScannerConfig (config.tls); `mode` 'reverse' (default) or 'exact'."""

    def __init__(self, config: ScannerConfig, mode: str = "reverse", threads: int = 0):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        self.config, self.mode, self.threads = config, mode, threads
        self._az = azimuths(config.h_fov_deg, config.h_step_deg)
        self._el = elevations(config.v_min_deg, config.v_max_deg, config.v_step_deg)

    @property
    def n_rays(self) -> int:
        """Rays of one exact scan (a pole row is one ray)."""
        pole = int(np.sum(np.abs(np.abs(self._el) - 90.0) < 1e-9))
        return (len(self._el) - pole) * len(self._az) + pole

    def density_at(self, r) -> np.ndarray:
        """Points per m² the angular steps give at range r (one per r·α_h × r·α_v)."""
        a_h, a_v = np.radians(self.config.h_step_deg), np.radians(self.config.v_step_deg)
        return 1.0 / (np.asarray(r, np.float64) ** 2 * a_h * a_v)

    def origin(self, world: GroundTruth, sp) -> np.ndarray:
        """The scanner's centre: sp (x, y, z) as given, or (x, y) at height_m above the floor."""
        sp = np.asarray(sp, np.float64).ravel()
        if len(sp) == 2:
            return np.array([sp[0], sp[1], world.floor_z + self.config.height_m])
        if len(sp) != 3:
            raise ValueError(f"sp must be (x, y, z) or (x, y), got {len(sp)} values")
        return sp

    def scan(self, world: GroundTruth, sp, rng: np.random.Generator | None = None) -> TlsScan:
        """One full scan from sp. rng None: no range noise (the reverse thinning then draws
        from a fixed seed, so the result is still reproducible)."""
        o = self.origin(world, sp)
        scan = self._reverse(world, o, rng) if self.mode == "reverse" else self._exact(world, o,
                                                                                        rng)
        world.drop_reference_pages()  # read by the next scan only: not resident till then
        return scan

    def _reverse(self, world: GroundTruth, o: np.ndarray, rng) -> TlsScan:
        from ess import _core

        cfg = self.config
        nadir = 90.0 + cfg.v_min_deg if cfg.v_min_deg > -90.0 else 0.0  # the blind cone below
        visible = tls_visibility(world.dense, o[None], world.voxel_centres, cfg.min_range_m,
                                 cfg.max_range_m, nadir, progress=False)[0]
        sel, r = reverse_candidates(world, o, visible, cfg, self.threads)
        draw = rng if rng is not None else np.random.default_rng(0)
        a_h, a_v = np.radians(cfg.h_step_deg), np.radians(cfg.v_step_deg)  # as density_at
        sel, r = _core._tls_thin(sel, r, draw.random(len(r)), a_h, a_v,
                                 world.reference_density)
        # rng None: the reference points themselves, bit for bit
        measured = None if rng is None else noisy_ranges(r, cfg, rng)
        points, ids, _ = _reference_arrays(world)
        return TlsScan(*_core._tls_points(points, ids, sel, r, measured, o, cfg.min_range_m,
                                          cfg.max_range_m))

    def _exact(self, world: GroundTruth, o: np.ndarray, rng) -> TlsScan:
        rows = max(1, EXACT_CHUNK_RAYS // max(1, len(self._az)))
        has_ids = world.has_reference
        pts, ids = [], []
        for a in range(0, len(self._el), rows):  # a chunk of elevation rows at a time
            dirs = directions(self._az, self._el[a:a + rows])
            rays, ranges, end = surface_hits(world, o, dirs, self.config.max_range_m,
                                             self.threads)
            p, kept = measure(o, dirs, ranges, self.config, rng, rows=rays)
            pts.append(p)
            if has_ids:
                vox = world.voxel_index(end[kept])
                ids.append(np.where(vox >= 0, world.voxel_object_ids[vox], NO_OBJECT))
            else:
                ids.append(np.full(len(p), NO_OBJECT, np.int32))
        return TlsScan(np.concatenate(pts) if pts else np.zeros((0, 3)),
                       np.concatenate(ids).astype(np.int32) if ids else np.zeros(0, np.int32))
