"""The PK phase's result (thesis §3.3): what `ess plan` writes and later stages read."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class ScanningPosition:
    x: float
    y: float
    z: float  # sensor height above the world frame's z = 0 (floor_z + scanner height)
    gain: int  # newly covered elements (2D cells or 3D voxels) when this SP was chosen
    coverage: float  # cumulative fraction of the model covered after this SP (in plan order)
    part: int = 0  # model part (§3.4.7); 0 when the model is not divided
    heading_deg: float = 0.0  # direction of travel on arrival (the scanner's field software)


@dataclass
class Plan:
    scanning_positions: list[ScanningPosition]  # in visiting order, the first at/near start
    path_length_m: float  # of the order driven (see `order`)
    greedy_path_length_m: float  # the thesis' greedy nearest-neighbour order
    path_xy: np.ndarray  # (M, 2) world points of the driven path through all SPs in order
    estimated_mission_time_s: float
    coverage: float  # fraction of the model covered by all SPs
    candidates_xy: np.ndarray  # (N, 2) all SPCs considered
    parameters: dict = field(default_factory=dict)  # everything used (config, seed, prior...)
    notes: list[str] = field(default_factory=list)  # what was limited, and why
    order: str = "improved"  # planner.order: 'improved' (2-opt / Or-opt) or the thesis' 'greedy'
    improved_path_length_m: float | None = None  # the improved order's length (None: unknown)
