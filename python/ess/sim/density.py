"""Density of a surface sample (points per m²), for TLS models that thin the reference cloud."""

from __future__ import annotations

import numpy as np

from ess.errors import InputError

DENSITY_SAMPLE = 500_000  # points used to estimate the reference density (enough: ±1 %)
DENSITY_QUERIES = 20_000
DENSITY_K = 8  # neighbours: πλd_k² ~ Gamma(k, 1), so λ = k / (π E[d_k²])


def estimate_density(points: np.ndarray, rng: np.random.Generator) -> float:
    """Points per m² of a uniform surface sample, from k-nearest-neighbour distances.

    A random subset is itself a uniform sample (of density f·λ), so a subset keeps it cheap.
    Edges bias low and thin double surfaces high; the world's shell (big planar faces) is
    what the caller passes when it has one.
    """
    from scipy.spatial import cKDTree

    n = len(points)
    if n < 4 * DENSITY_K:
        raise InputError(f"too few reference points ({n}) to estimate their density")
    frac = min(1.0, DENSITY_SAMPLE / n)
    sub = points[rng.random(n) < frac] if frac < 1 else points
    tree = cKDTree(sub)
    q = sub[rng.choice(len(sub), min(DENSITY_QUERIES, len(sub)), replace=False)]
    d, _ = tree.query(q, k=DENSITY_K + 1)  # the first neighbour is the point itself
    return float(DENSITY_K / (np.pi * np.mean(d[:, -1] ** 2)) / (len(sub) / n))
