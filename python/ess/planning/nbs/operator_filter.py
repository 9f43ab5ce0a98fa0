"""The operator filter (§3.4.3): the person walking behind the robot is not an obstacle."""

from __future__ import annotations

import math

import numpy as np


def operator_mask(points: np.ndarray, origin, yaw: float, sector_deg: float,
                  distance_m: float) -> np.ndarray:
    """True for points to keep: not in the sector behind the robot closer than distance_m,
    where the operator walks (§3.4.3)."""
    d = points[:, :2] - np.asarray(origin[:2])
    # Bearing of each point relative to straight behind the robot, wrapped to [-180, 180).
    rel = np.degrees(np.arctan2(d[:, 1], d[:, 0])) - math.degrees(yaw) - 180.0
    rel = (rel + 180.0) % 360.0 - 180.0
    near = np.hypot(d[:, 0], d[:, 1]) < distance_m
    return ~(near & (np.abs(rel) <= sector_deg / 2))
