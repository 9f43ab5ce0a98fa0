"""The NBS phase (thesis §3.4) as one object that owns its models and every rule.

Whoever drives the robot (the simulator's mission, the ROS node) feeds it what the robot
senses and asks where to scan next; it never drives, never waits and knows neither of them:

    phase = NbsPhase(config, resolution, floor_z, start_xy, rng)
    phase.add_cloud(points, sensor_pose)      # every LiDAR cloud, at the pose it was taken
    phase.add_scan((x, y, z), prior=True)     # a TLS scan of the PK plan: approximated later
    phase.finish_prior()                      # the batch static approximation (§3.4.3)
    decision = phase.next_scan()              # §3.4.4–§3.4.6, from the last cloud's pose
    phase.add_scan((x, y, z))                 # an NBS scan: approximated at once

The rules it applies: points that are not finite are dropped; the operator's sector behind
the robot is filtered (60°, 2 m); clouds are thinned to one point per voxel and inserted
lazily; the dynamic-object eraser runs with every n-th cloud; the static model gets all PK
SPs in one batch, then one SP at a time; the next SP is the best-gain candidate, and a best
gain below the threshold sends the robot back to the start (once more from there when
`after_return: continue`).

With `planner.part_mode: sequential` and the division of the PK phase (`use_parts`), the
parts are processed one after another (§3.4.7, ess.planning.nbs.parts): `pk_due` says which
PK SPs are scanned now, decisions are restricted to the current part, and a decision
'next_part' says the part is done; `take_part_events` gives what the journal should say.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ess.config import Config
from ess.maps import DenseGrid, OccupancyMap
from ess.planning.grid2d import FREE
from ess.planning.nbs.core import approximate_static, approximate_static_batch
from ess.planning.nbs.decision import Decision, NbsPlanner
from ess.planning.nbs.operator_filter import operator_mask
from ess.planning.nbs.parts import PartSchedule
from ess.pointcloud import downsample, finite_rows


@dataclass
class CloudUse:
    """What one LiDAR cloud did to the dynamic model."""

    inserted: int  # points inserted (after filtering and thinning)
    dropped: int  # points that were not finite
    filtered: int  # points in the operator's sector
    erased: int  # occupied voxels the eraser set free (0 when it did not run)


class NbsPhase:
    """Models, counters and the §3.4 rules of one mission (see the module doc)."""

    def __init__(self, config: Config, resolution: float, floor_z: float, start_xy,
                 rng: np.random.Generator):
        self.config, self.resolution, self.floor_z = config, float(resolution), float(floor_z)
        self.start_xy = (float(start_xy[0]), float(start_xy[1]))
        self.dynamic = OccupancyMap(self.resolution)  # from the LiDAR (§3.4.3)
        self.static = OccupancyMap(self.resolution)  # the approximated TLS scans
        self.planner = NbsPlanner(config, self.floor_z, self.start_xy, rng)
        self.scans: list[tuple[float, float, float]] = []  # sensor positions, in order
        self.approximated = 0  # scans[:approximated] are in the static model
        self.static_updates = 0
        self.clouds = self.dropped_points = self.filtered_points = self.erased_voxels = 0
        self.last_pose: np.ndarray | None = None  # (x, y, z, yaw) of the last cloud's sensor
        self._stale = False  # clouds inserted lazily since the last update_inner()
        # Dense snapshots of the models as they are now (absent: not made yet, or changed
        # since): the static update, the decision and the scores read the same model state.
        # The dynamic one follows every cloud (add_cloud), the static one each one-SP static
        # update; their clearance fields are made again when next asked for.
        self._grids: dict[str, DenseGrid] = {}
        self._returned = False  # went back to the start since the last scan
        self.parts: PartSchedule | None = None  # the parts one after another (§3.4.7)

    # --- the model division (§3.4.7) ---------------------------------------------------
    def use_parts(self, parts, pk_sps, max_sps: int) -> bool:
        """Processes the parts of `parts` (a PartMap, or None) one after another when the
        config says `planner.part_mode: sequential`; returns whether it does. pk_sps: the
        plan's SPs (x, y) in visiting order; max_sps: all SPs of the mission."""
        if parts is None or parts.k < 2 or self.config.planner.part_mode != "sequential":
            return False
        self.parts = PartSchedule(parts, pk_sps, max_sps)
        return True

    def pk_due(self, xy) -> bool:
        """Whether the PK SP at xy is scanned now (not while an earlier part's NBS runs)."""
        return self.parts is None or self.parts.due(xy)

    def take_part_events(self) -> list[dict]:
        """Part starts and ends since the last call (oldest first), for the journal."""
        return [] if self.parts is None else self.parts.take_events()

    # --- what the robot senses ----------------------------------------------------------
    def add_cloud(self, points, sensor_pose) -> CloudUse:
        """One LiDAR cloud in the map frame, taken from sensor_pose (x, y, z, yaw)."""
        nbs = self.config.nbs
        pose = np.asarray(sensor_pose, np.float64).reshape(-1)
        if pose.shape != (4,) or not np.isfinite(pose).all():
            raise ValueError(f"sensor_pose must be 4 finite numbers (x, y, z, yaw), got {pose}")
        points = np.asarray(points, np.float64).reshape(-1, 3)
        self.last_pose = pose
        finite = finite_rows(points)
        dropped = int((~finite).sum())
        points = points[finite]
        kept = len(points)
        if nbs.operator_filter:
            points = points[operator_mask(points, pose[:3], pose[3], nbs.operator_sector_deg,
                                          nbs.operator_distance_m)]
        filtered = kept - len(points)
        self.dropped_points += dropped
        self.filtered_points += filtered
        points = downsample(points, self.resolution)
        if len(points) == 0:
            return CloudUse(0, dropped, filtered, 0)  # an empty cloud changes nothing
        self.clouds += 1
        # The dynamic-object eraser on every n-th cloud, in the same pass as the insertion.
        erase = bool(nbs.eraser_every) and self.clouds % nbs.eraser_every == 0
        # The dynamic snapshot follows the model cloud by cloud (made at the first one, or
        # again after a resume): the scores and the static update find it current instead
        # of reading the whole tree again.
        if "dynamic" not in self._grids:
            self._grids["dynamic"] = DenseGrid.from_map(self.dynamic, clearance=False)
        _, erased = self.dynamic.insert_point_cloud_parallel(
            points, pose[:3], self.config.lidar.max_range_m, erase=erase,
            follow=self._grids["dynamic"])
        self.erased_voxels += erased
        self._stale = True
        return CloudUse(len(points), dropped, filtered, erased)

    def add_scan(self, position, prior: bool = False) -> dict | None:
        """A TLS scan from the sensor position (x, y, z). A scan of the PK plan (prior=True)
        waits for finish_prior(); any other is approximated into the static model at once
        (pending PK scans with it). Returns the static update's counts, or None."""
        p = tuple(float(v) for v in np.asarray(position, np.float64).reshape(-1))
        if len(p) != 3 or not np.isfinite(p).all():
            raise ValueError(f"position must be 3 finite numbers (x, y, z), got {position}")
        self.scans.append(p)
        self._returned = False
        if self.parts is not None and not prior:
            self.parts.nbs_scans += 1
        return None if prior else self.finish_prior()

    def finish_prior(self) -> dict | None:
        """Approximates every scan not yet in the static model, on one snapshot of the
        dynamic model (the batch after the PK scans, §3.4.3). None when there was none."""
        pending = self.scans[self.approximated:]
        if not pending:
            return None
        tls = self.config.tls
        t0 = time.perf_counter()
        grid = self.grid("dynamic")  # the model as it is: its tree is not read again
        if len(pending) == 1:  # the static snapshot, when there is one, follows in place
            stats = approximate_static(self.static, self.dynamic, pending[0], tls,
                                       dynamic_grid=grid,
                                       static_grid=self.grid("static", cached_only=True))
        else:
            stats = approximate_static_batch(self.static, self.dynamic, pending, tls, grid)
            self._grids.pop("static", None)
        self.approximated = len(self.scans)
        self.static_updates += 1
        return {"positions": len(pending), "compute_s": time.perf_counter() - t0, **stats}

    # --- decisions ----------------------------------------------------------------------
    def next_scan(self, position=None) -> Decision:
        """Where to scan next (§3.4.6), from `position` (x, y) or the last cloud's pose.

        action 'scan': go to target and scan; 'return': go to the start and ask again from
        there; 'end': go to the start, the phase is over; 'next_part' (sequential parts only):
        the current part is done, go on with the next part's PK SPs, then ask again. Pending
        PK scans are approximated first. `compute_s` of the decision holds its time."""
        t0 = time.perf_counter()
        self.finish_prior()
        if position is None:
            if self.last_pose is None:
                raise ValueError("next_scan needs a position before the first cloud")
            position = self.last_pose[:2]
        position = tuple(float(v) for v in position[:2])
        if self.parts is not None:
            decision = self._next_in_part(position)
        else:
            decision = self.planner.decide(self._world_model(), self.static, position,
                                           static_grid=self.grid("static"))
        if decision.action == "return":
            if self._returned or self.config.nbs.after_return == "stop":
                decision.action = "end"
            self._returned = True
        decision.compute_s = time.perf_counter() - t0
        return decision

    def _next_in_part(self, position) -> Decision:
        """The decision restricted to the current part; 'next_part' when it is done (the
        last part's end is §3.4.6's return to the start)."""
        parts = self.parts
        if parts.share is None:
            parts.begin_nbs(len(self.scans))
        part = parts.current
        if parts.share_used:
            why = f"its share of {parts.share} NBS SPs is used"
            decision = Decision("end" if parts.last else "return", f"part {part}: {why}")
        else:
            decision = self.planner.decide(self._world_model(), self.static, position,
                                           parts.region(), static_grid=self.grid("static"))
            why = decision.reason
            decision.reason = f"part {part}: {decision.reason}"
        decision.part = part
        if decision.action == "scan":
            return decision
        parts.end(why)
        if part < parts.current:  # a next part has begun
            decision.action = "next_part"
            decision.reason += f"; part {parts.current} starts"
        return decision

    def reject(self, target) -> None:
        """A target the robot could not reach: no candidate near it again."""
        self.planner.rejected.append((float(target[0]), float(target[1])))

    def footprint_free(self, xy) -> np.ndarray:
        """(N,) bool: whether the robot's footprint at each of the (N, 2) positions is known
        free in the dynamic model (a safe place to go back to, §3.5.1). One grid for all."""
        grid = self.planner.footprint_grid(self._world_model())
        cells = grid.world_to_cell(np.asarray(xy, np.float64).reshape(-1, 2))
        inside = grid.contains(cells)
        free = np.zeros(len(cells), bool)
        free[inside] = grid.data[cells[inside, 1], cells[inside, 0]] == FREE
        return free

    def grid(self, model: str, cached_only: bool = False) -> DenseGrid | None:
        """The dense snapshot (with clearance fields) of the 'dynamic' or 'static' model as
        it is now, made once (the dynamic one follows every cloud, add_cloud); cached_only:
        None unless it was made, its clearance fields perhaps stale."""
        if cached_only:
            return self._grids.get(model)
        if model not in self._grids:
            source = self.dynamic_model() if model == "dynamic" else self.static
            self._grids[model] = DenseGrid.from_map(source)
        grid = self._grids[model]
        if not grid.has_clearance:  # states followed the model since the fields were made
            grid.refresh_clearance()
        return grid

    def _world_model(self) -> OccupancyMap | DenseGrid:
        """The dynamic model for projections: its snapshot when one is at hand (the same
        2D grid, cheaper), else the model."""
        return self.grid("dynamic", cached_only=True) or self.dynamic_model()

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_grids"] = {}  # snapshots are made again, not checkpointed
        return state

    def dynamic_model(self) -> OccupancyMap:
        """The dynamic model, its inner nodes brought up to date for reading."""
        if self._stale:
            self.dynamic.update_inner()
            self._stale = False
        return self.dynamic
