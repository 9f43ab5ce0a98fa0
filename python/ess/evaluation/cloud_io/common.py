"""What every reader of ess.evaluation.cloud_io shares: the result type, the chunked
thinning and gathering into one preallocated array, and the one-line error."""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ess.errors import InputError
from ess.pointcloud import finite_rows

log = logging.getLogger(__name__)

CHUNK = 1 << 20  # records per read: ~25 MB of float64 x,y,z beside the output, few calls
THINNING_SEED = 10  # fixed: the same file and max_points give the same thinned cloud
SCAN_NAMES = ("scan", "scan_index")  # per-point scan properties of PLY/PCD (ESS writes "scan")
OBJECT_NAME = "object_id"  # ESS's per-point object id (row of objects.csv, < 0 shell)


@dataclass
class GatheredCloud:
    """A point cloud in the world frame, with the per-point attributes the file carries."""

    points: np.ndarray  # (N,3) float64, world frame (the file's common frame), all finite
    scan: np.ndarray | None  # (N,) int32 0-based scan index, None if the file has none
    object_id: np.ndarray | None  # (N,) int32 (ESS clouds), None if the file has none
    source: Path

    def __len__(self) -> int:
        return len(self.points)


class Thinning:
    """An exact uniform sample of `want` of `total` records, drawn chunk by chunk.

    Each chunk gets a hypergeometric share of what is still wanted (the law of how many of a
    uniform sample fall into it), then that many of its rows at random: the union is a
    uniform sample without replacement, and no array of `total` indices is ever built.
    """

    def __init__(self, total: int, max_points: int | None):
        self.left = total
        self.want = total if max_points is None else min(total, max_points)
        self.everything = self.want == total
        self._rng = np.random.default_rng(THINNING_SEED)

    def pick(self, n: int) -> np.ndarray | None:
        """Sorted rows to keep of the next n records; None keeps them all."""
        if self.everything:
            return None
        n = min(n, self.left)  # a file with more records than announced is caught by Gather
        k = (self.want if n >= self.left
             else int(self._rng.hypergeometric(n, self.left - n, self.want)) if self.want else 0)
        self.left -= n
        self.want -= k
        return np.sort(self._rng.choice(n, k, replace=False))


class Gather:
    """Fills one preallocated output chunk by chunk, dropping non-finite rows in place."""

    def __init__(self, path: Path, capacity: int, scan: bool, object_id: bool,
                 scan_dtype: type = np.int32):
        self.path = path
        self.points = np.empty((capacity, 3), np.float64)
        self.scan = np.empty(capacity, scan_dtype) if scan else None
        self.object_id = np.empty(capacity, np.int32) if object_id else None
        self.n = 0
        self.nonfinite = 0

    def add(self, xyz: Sequence[np.ndarray], keep: np.ndarray | None = None,
            scan: np.ndarray | int | None = None, object_id: np.ndarray | None = None,
            transform: Callable[[np.ndarray], None] | None = None,
            finite: bool = False) -> None:
        """Appends the rows `keep` (indices or mask; None = all) of one chunk.

        transform(block) moves the (m,3) float64 block into the world frame in place;
        finite=True skips the check for non-finite rows (integer coordinates: LAS).
        """
        if keep is not None:
            xyz = [c[keep] for c in xyz]
            scan = scan[keep] if isinstance(scan, np.ndarray) else scan
            object_id = object_id[keep] if object_id is not None else None
        m = len(xyz[0])
        if self.n + m > len(self.points):
            raise InputError(f"holds more points than its header announces "
                             f"({len(self.points)})", path=self.path)
        block = self.points[self.n:self.n + m]
        for axis in range(3):
            block[:, axis] = xyz[axis]
        if transform is not None:
            transform(block)
        ok = None if finite else finite_rows(block)
        kept = m if ok is None else int(ok.sum())
        if kept < m:  # rare: compact the block instead of masking every chunk
            self.nonfinite += m - kept
            block[:kept] = block[ok]
            scan = scan[ok] if isinstance(scan, np.ndarray) else scan
            object_id = object_id[ok] if object_id is not None else None
        if self.scan is not None:
            self.scan[self.n:self.n + kept] = scan
        if self.object_id is not None:
            self.object_id[self.n:self.n + kept] = object_id
        self.n += kept

    def finish(self) -> GatheredCloud:
        """Trims the output to the rows written (in place, no copy of the points)."""
        if self.nonfinite:
            log.warning("%s: dropped %d points with a non-finite coordinate", self.path,
                        self.nonfinite)
        if self.n == 0:
            raise InputError("holds no valid points", path=self.path)
        if self.n < len(self.points):  # invalid/non-finite rows were dropped
            self.points.resize((self.n, 3), refcheck=False)  # no views of it are alive
            for a in (self.scan, self.object_id):
                if a is not None:
                    a.resize(self.n, refcheck=False)
        return GatheredCloud(self.points, self.scan, self.object_id, self.path)


def unreadable(kind: str, path: Path, ex: BaseException) -> InputError:
    """The library's complaint in one line (libE57 appends a debug dump), naming the file."""
    text = str(ex).strip()
    said = (text.splitlines()[0] if text else type(ex).__name__).strip()
    return InputError(f"corrupt or truncated {kind} file ({said})", path=path)


def gather_table(path: Path, body: np.ndarray, names: Iterable[str],
                  max_points: int | None) -> GatheredCloud:
    """x,y,z and the optional scan/object_id columns of a structured array, in chunks."""
    names = list(names)
    missing = [c for c in "xyz" if c not in names]
    if missing:
        raise InputError(f"no {', '.join(missing)} field (it has {', '.join(names)})",
                         path=path)
    scan_name = next((n for n in SCAN_NAMES if n in names), None)
    object_name = OBJECT_NAME if OBJECT_NAME in names else None
    for name in (scan_name, object_name):
        if name is not None and not np.issubdtype(body.dtype[name], np.integer):
            raise InputError(f"field '{name}' must be an integer (it is {body.dtype[name]})",
                             path=path)
    thin = Thinning(len(body), max_points)
    gather = Gather(path, thin.want, scan=scan_name is not None,
                     object_id=object_name is not None)
    for start in range(0, len(body), CHUNK):
        rows = body[start:start + CHUNK]
        gather.add([rows["x"], rows["y"], rows["z"]], thin.pick(len(rows)),
                   scan=rows[scan_name] if scan_name else None,
                   object_id=rows[object_name] if object_name else None)
    return gather.finish()
