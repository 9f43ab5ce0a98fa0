"""Where inside an occupied voxel a ray meets the surface: one plane per voxel (a surfel),
fitted to the reference points the voxel holds.

The truth's voxels are the world's surfaces at its resolution; the surface itself lies
somewhere inside each of them. A LiDAR ray that stopped where it enters its first occupied
voxel would measure every surface up to one voxel in front of where it is -- half of the noisy
points would then fall in the free voxel before the surface. With a surfel the ray ends where
it crosses the voxel's plane (the centroid of its points, the normal of their least spread),
kept inside the voxel; a voxel with too few points for a plane keeps the entry point.
"""

from __future__ import annotations

import numpy as np

MIN_POINTS = 3  # fewer points in a voxel: no plane (the reference points are exact samples)


def fit_surfels(points: np.ndarray, voxel: np.ndarray, n_voxels: int) -> tuple[np.ndarray,
                                                                               np.ndarray]:
    """(V,3) centroids and (V,3) unit normals; NaN centroids where a voxel holds no point,
    NaN normals where it holds fewer than MIN_POINTS.

    points: (N,3) reference points; voxel: (N,) the index of each point's voxel (-1: none)."""
    ok = voxel >= 0
    every = bool(ok.all())
    v = voxel if every else voxel[ok]

    def column(i: int) -> np.ndarray:  # one coordinate in float64: N values, not (N,3)
        c = np.asarray(points[:, i], np.float64)
        return c if every else c[ok]

    count = np.bincount(v, minlength=n_voxels).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        sums = np.stack([np.bincount(v, column(i), n_voxels) for i in range(3)], 1)
        centroid = sums / count[:, None]
    # Centred first: the covariance of a 1 cm patch 50 m out stays exact. Column by column,
    # so 10^8 points need 3 float64 columns at a time, not four (N,3) arrays.
    d = [column(i) - centroid[v, i] for i in range(3)]
    cov = np.empty((n_voxels, 3, 3))
    for i in range(3):
        for j in range(i, 3):
            cov[:, i, j] = cov[:, j, i] = np.bincount(v, d[i] * d[j], n_voxels)
    del d
    enough = count >= MIN_POINTS
    normal = np.full((n_voxels, 3), np.nan)
    _, vectors = np.linalg.eigh(cov[enough])  # eigenvalues ascending: column 0 is the normal
    normal[enough] = vectors[:, :, 0]
    return centroid, normal
