"""Estimated 6D pose error of every object (§3.6.2, Figs. 3.11 / 4.3 / 4.4 / 4.19).

Each object's reference points at its twin pose are aligned into the gathered cloud cropped
around it by PCL's ICP (the core runs all objects in parallel). The transform, taken about the
object's twin position, is its pose error: for an object that stands where the twin says,
noise or too few points; for a moved one, its shift. An object is evaluable only when enough
of its aligned surface has gathered points close by (config evaluation.min_points,
min_observed, inlier_m); otherwise it gets no error at all — a sparse fit can land an object
on its neighbour (§3.6.2), and reporting that as a measured error would mislead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ess.config import EvaluationConfig
from ess.evaluation.objects import WorldObjects, object_points
from ess.evaluation.registration import align_objects
from ess.pointcloud import downsample

ERROR_NAMES = ("dx", "dy", "dz", "droll", "dpitch", "dyaw")


@dataclass(frozen=True)
class PoseErrors:
    errors: np.ndarray  # (K, 6) dx, dy, dz (m), droll, dpitch, dyaw (rad); NaN: not evaluable
    fitness: np.ndarray  # (K,) ICP mean squared correspondence distance (m²)
    crop_points: np.ndarray  # (K,) gathered points in the object's crop
    surface_points: np.ndarray  # (K,) the object's (thinned) reference points aligned
    inliers: np.ndarray  # (K,) of those, how many have a gathered point within inlier_m
    evaluable: np.ndarray  # (K,) bool

    @property
    def observed(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.surface_points > 0, self.inliers / self.surface_points, 0.0)

    def percentiles(self, ps=(10, 25, 50, 75, 90)) -> dict:
        """Per axis, percentiles of the evaluable objects' errors (Fig. 4.18 plots these)."""
        ok = self.evaluable
        out = {}
        for i, name in enumerate(ERROR_NAMES):
            e = self.errors[ok, i]
            out[name] = ({f"p{p}": float(np.percentile(e, p)) for p in ps} if len(e) else {})
            if len(e):
                out[name]["median_abs"] = float(np.median(np.abs(e)))
        return out


def _sources(objects: WorldObjects, points, ids, voxel: float):
    groups = object_points(points, ids, len(objects))
    thinned = [downsample(g, voxel, method="first") if len(g) else g.reshape(0, 3)
               for g in groups]
    sizes = np.array([len(t) for t in thinned], np.int64)
    offsets = np.r_[0, np.cumsum(sizes)].astype(np.int64)
    source = (np.concatenate(thinned).astype(np.float32) if sizes.sum()
              else np.zeros((0, 3), np.float32))
    return source, offsets


def object_pose_errors(objects: WorldObjects, ref_points: np.ndarray, ref_ids: np.ndarray,
                       gathered: np.ndarray, cfg: EvaluationConfig,
                       threads: int = 0) -> PoseErrors:
    """Aligns every object of `objects` (the twin) with reference points ref_points/ref_ids
    (the twin's reference.ply) into `gathered`."""
    source, offsets = _sources(objects, ref_points, ref_ids, cfg.source_voxel_m)
    origins = np.ascontiguousarray(objects.poses[:, :3], np.float64)
    schedule = sorted(cfg.icp_schedule_m, reverse=True)  # coarse to fine
    result = align_objects(source, offsets, origins, gathered,
                           crop_margin_m=cfg.crop_margin_m, schedule_m=schedule,
                           max_iterations=cfg.icp_max_iterations,
                           min_target_points=cfg.min_points,
                           max_target_points=cfg.max_target_points,
                           inlier_m=cfg.inlier_m, threads=threads)
    errors = result.pose_errors()
    out = PoseErrors(errors, result.fitness, result.target_points, np.diff(offsets),
                     result.inliers, np.zeros(len(objects), bool))
    out.evaluable[:] = (result.converged & (out.inliers >= cfg.min_points)
                        & (out.observed >= cfg.min_observed))  # observed: one definition
    errors[~out.evaluable] = math.nan
    return out
