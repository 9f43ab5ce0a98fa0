"""The gathered cloud of a mission folder, with the index of the scan each point came from.

ESS missions store their TLS points in tls.laz (x, y, z, object_id, scan; config
output.format) or tls.ply (the same rows uncompressed; missions of earlier versions and
output.format ply); the frontier baseline has no TLS and its gathered cloud is the LiDAR map
(gathered.laz / gathered.ply, §4.1). Missions written before tls.ply carried the scan index
get it back from the journal, whose `scan` lines record how many points each scan added, in
the order they were appended (before TLS thinning existed, so the counts match).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ess.errors import InputError
from ess.journal import read_journal
from ess.sim.clouds import read_cloud_file

SOURCES = ("tls.laz", "tls.ply", "gathered.laz", "gathered.ply")  # the first that holds points


@dataclass(frozen=True)
class Gathered:
    points: np.ndarray  # (N, 3) float32, world frame
    scan: np.ndarray | None  # (N,) int32 0-based scan index, None when unknown
    source: Path

    @property
    def scans(self) -> int:
        return int(self.scan.max()) + 1 if self.scan is not None and len(self.scan) else 0

    def first(self, k: int) -> np.ndarray:
        """The points of the first k scans."""
        return self.points if self.scan is None else self.points[self.scan < k]

    def groups(self, ks: list[int]) -> list[np.ndarray]:
        """The points of scans [0, k1), [k1, k2), ... for increasing ks."""
        if self.scan is None:
            return [self.points]
        edges = [0, *ks]
        return [self.points[(self.scan >= a) & (self.scan < b)] for a, b in zip(edges, edges[1:])]


def _scan_from_journal(mission: Path, n: int) -> np.ndarray | None:
    journal = mission / "journal.jsonl"
    if not journal.is_file():
        return None
    counts = [int(e.get("points", -1)) for e in read_journal(journal) if e["event"] == "scan"]
    if not counts or min(counts) < 0 or sum(counts) != n:
        return None
    return np.repeat(np.arange(len(counts), dtype=np.int32), counts)


def load_gathered(mission_dir: str | Path) -> Gathered:
    """tls.laz / tls.ply if it holds points, else gathered.laz / gathered.ply (the frontier
    baseline's LiDAR map)."""
    mission = Path(mission_dir)
    if not mission.is_dir():
        raise InputError("no such mission folder", path=mission)
    for name in SOURCES:
        path = mission / name
        if not path.is_file():
            continue
        points, _, scan = read_cloud_file(path)
        if not len(points):
            continue
        if not np.isfinite(points).all():
            raise InputError("the cloud has non-finite points", path=path)
        if scan is None and name.startswith("tls."):
            scan = _scan_from_journal(mission, len(points))
        return Gathered(np.ascontiguousarray(points, np.float32), scan, path)
    raise InputError(f"no gathered points: none of {', '.join(SOURCES)} holds any", path=mission)
