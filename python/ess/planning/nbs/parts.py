"""The parts processed one after another in the NBS phase (§3.4.7, the second way).

`planner.part_mode: sequential` with `planner.parts` k > 1: the PK phase plans each part's
SPs (ess.planning.pk, its path part after part), and the mission then works through the parts
in their order: the PK SPs of part i, then NBS decisions restricted to part i (candidates only
inside it, gain only for unknown voxels inside it), until part i's NBS stops, then part i+1.

When part i's NBS stops (the thesis leaves it open; our rule):
- its best gain is below `nbs.gain_threshold`, or no candidate inside it can be reached
  (the §3.4.6 rule, applied to the part: instead of returning to the start, the next part
  starts; only the last part returns to the start as in the undivided mission), or
- its share of the mission's SPs is used. The share is fixed when the part's NBS begins: the
  SPs still free (nbs.max_sps minus the scans done minus the PK SPs of the later parts),
  split evenly over this and the later parts, rounded up (the remainder goes to the earlier
  parts). A part that stops early leaves its unused SPs to the later ones, as the shares are
  computed anew at each part's start.

`PartSchedule` holds that state; NbsPhase (ess.planning.nbs.phase) applies it, so the
simulator's mission and the ROS node get the same behaviour.
"""

from __future__ import annotations

import math

import numpy as np

from ess.planning.division import PartMap


class PartRegion:
    """Part `part` of a PartMap as a Region of ess.planning.nbs.decision."""

    def __init__(self, parts: PartMap, part: int):
        self.parts, self.part = parts, int(part)

    def __call__(self, xy) -> np.ndarray:
        return self.parts.part_at(xy) == self.part

    def plane_mask(self) -> tuple[np.ndarray, float, tuple[float, float]]:
        """(mask, resolution, origin): the part as the core's gain takes a region."""
        return self.parts.labels == self.part, self.parts.resolution, self.parts.origin


class PartSchedule:
    """Which part is being processed, its SP share and the part events (see the module doc).

    parts: the division of the PK phase. pk_sps: the plan's SPs (x, y) in visiting order.
    max_sps: all SPs of the mission (PK included), as the controller counts them.
    """

    def __init__(self, parts: PartMap, pk_sps, max_sps: int):
        self.parts, self.max_sps = parts, int(max_sps)
        xy = np.asarray(list(pk_sps), np.float64).reshape(-1, 2)
        self.pk_parts = parts.part_at(xy) if len(xy) else np.zeros(0, np.int64)
        # The first SP may be the start (first: start), in any part; the others must come
        # part after part (pk.py routes them so), or a part would be left and come back to.
        if np.any(np.diff(self.pk_parts[1:]) < 0):
            raise ValueError(f"PK SPs not in part order: parts {self.pk_parts.tolist()}")
        self.current = 0
        self.share: int | None = None  # NBS SPs of the current part; None: its NBS not begun
        self.nbs_scans = 0  # NBS scans in the current part
        self.events: list[dict] = [{"part": 0, "kind": "start", "of": parts.k,
                                    "pk_sps": int(np.sum(self.pk_parts == 0))}]

    @property
    def k(self) -> int:
        return self.parts.k

    @property
    def last(self) -> bool:
        return self.current == self.k - 1

    def region(self) -> PartRegion:
        return PartRegion(self.parts, self.current)

    def due(self, xy) -> bool:
        """Whether a PK SP at xy is scanned now: not while an earlier part is processed."""
        return int(self.parts.part_at(np.asarray(xy, np.float64)[None, :2])[0]) <= self.current

    def begin_nbs(self, scans_done: int) -> None:
        """The current part's NBS begins: fix its share of the SPs left."""
        later_pk = int(np.sum(self.pk_parts > self.current))
        free = max(0, self.max_sps - int(scans_done) - later_pk)
        self.share = math.ceil(free / (self.k - self.current))
        self.nbs_scans = 0
        self.events.append({"part": self.current, "kind": "nbs", "share": self.share,
                            "sps_left": free})

    @property
    def share_used(self) -> bool:
        return self.share is not None and self.nbs_scans >= self.share

    def end(self, reason: str) -> None:
        """The current part is done; the next one (if any) starts."""
        self.events.append({"part": self.current, "kind": "end", "reason": reason,
                            "nbs_scans": self.nbs_scans})
        if not self.last:
            self.current += 1
            self.share, self.nbs_scans = None, 0
            self.events.append({"part": self.current, "kind": "start", "of": self.k,
                                "pk_sps": int(np.sum(self.pk_parts == self.current))})

    def take_events(self) -> list[dict]:
        """The part events since the last call (for the journal), oldest first."""
        out, self.events = self.events, []
        return out
