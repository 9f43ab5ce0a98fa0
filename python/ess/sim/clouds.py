"""Point-cloud files of the simulator and the robot: an incremental cloud writer (downsampling
lives in ess.pointcloud, shared with the NBS phase).

`CloudWriter` appends clouds scan after scan to a hidden PLY file beside the target (lidar.laz,
tls.laz of a mission; or .ply, the format of the target's suffix) in the reference cloud's
format (float x, y, z, int object_id, so `ess.world.reference.read_ply` reads it), with
`scans=True` one more `int scan` property (the 0-based index of the TLS scan a point came
from: the evaluation scores the first k scans of a mission, §4.3). With `voxel` > 0 each
appended cloud (one scan) is thinned to its first point per voxel of that edge, with that
point's object id and scan. The header has a fixed length (a padding comment absorbs the
digits of the count), so `flush()` patches the count in place and the hidden file is a valid
PLY after every flush: it is the journal a resumed mission cuts back (sync/reopen).

`close()` puts the target in place in one rename: a .ply target is the hidden file itself;
a .laz target is written from it chunk by chunk (ess.sim.laz, bounded memory) under another
hidden name, renamed into place, and the PLY journal is removed. The target never exists
half-written.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from ess.errors import InputError
from ess.fileio import Transactional, atomic_path
from ess.pointcloud import first_per_voxel
from ess.sim import laz
from ess.world.reference import PLY_DTYPE, PLY_SCAN_DTYPE, read_scans_ply

NO_OBJECT = np.iinfo(np.int32).min  # object id of a point that belongs to no known object
_COUNT_DIGITS = 20  # room in the header for any int64 count
FORMATS = (".laz", ".ply")  # the targets a CloudWriter writes (by the path's suffix)


def cloud_path(folder: str | os.PathLike, stem: str, fmt: str) -> Path:
    """The file of a mission folder's cloud `stem` (tls, lidar, gathered) in format `fmt`
    ('laz' or 'ply', config output.format)."""
    return Path(folder) / f"{stem}.{fmt}"


def find_cloud(folder: str | os.PathLike, stem: str) -> Path | None:
    """The folder's cloud `stem` in whichever format it was written (LAZ first: a folder holds
    one of them), None when there is none."""
    for suffix in FORMATS:
        path = Path(folder) / f"{stem}{suffix}"
        if path.is_file():
            return path
    return None


def read_cloud_file(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(points (N,3) float32, object ids (N,) int32, scan (N,) int32 or None) of a cloud
    CloudWriter wrote, .laz or .ply."""
    path = Path(path)
    return laz.read_laz(path) if path.suffix.lower() == ".laz" else read_scans_ply(path)


class CloudWriter(Transactional):
    """Appends clouds to `path` (.laz or .ply; written under a hidden name, put into place by
    close()); `voxel` > 0 thins each appended cloud to its first point per voxel."""

    def __init__(self, path: str | os.PathLike, comment: str = "ESS simulated cloud",
                 scans: bool = False, voxel: float = 0.0, progress: bool = True):
        self.path = Path(path)
        if self.path.suffix.lower() not in FORMATS:
            raise ValueError(f"{self.path}: a cloud is written as {' or '.join(FORMATS)}")
        if not voxel >= 0:
            raise ValueError(f"voxel must be >= 0 m (0: every point), got {voxel}")
        self.dtype = PLY_SCAN_DTYPE if scans else PLY_DTYPE
        self.voxel, self.progress = float(voxel), progress
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".partial",
                                   dir=self.path.parent)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # an ordinary file once renamed, not mkstemp's 0600
        self.partial_path = Path(tmp)
        self._file = os.fdopen(fd, "w+b")
        self._comment = " ".join(comment.split())  # one header line
        self.count = 0
        self._file.write(self._header())

    def _header(self) -> bytes:
        n = str(self.count)
        return ("ply\nformat binary_little_endian 1.0\n"
                f"comment {self._comment}\n"
                f"comment object_id >= 0: row of objects.csv, < 0: shell, {NO_OBJECT}: none\n"
                f"comment {' ' * (_COUNT_DIGITS - len(n))}\n"  # keeps the header's length
                f"element vertex {n}\n"
                "property float x\nproperty float y\nproperty float z\nproperty int object_id\n"
                + "property int scan\n" * ("scan" in self.dtype.names) +
                "end_header\n").encode("ascii")

    def append(self, points: np.ndarray, object_ids: np.ndarray | None = None,
               scan: int = -1) -> int:
        """Writes the finite points (ids default to NO_OBJECT; `scan` is stored only by a
        writer made with scans=True), thinned to the writer's voxel; returns how many were
        written."""
        if self._file.closed:
            raise ValueError(f"{self.path}: the writer is closed")
        pts = np.asarray(points, np.float64).reshape(-1, 3)
        ids = (np.full(len(pts), NO_OBJECT, np.int32) if object_ids is None
               else np.asarray(object_ids).reshape(-1))
        if len(ids) != len(pts):
            raise ValueError(f"{len(pts)} points but {len(ids)} object ids")
        if self.voxel > 0:  # first point per voxel, kept in the order they were measured
            keep = first_per_voxel(pts, self.voxel)
        else:
            keep = np.flatnonzero(np.isfinite(pts).all(axis=1))
        body = np.empty(len(keep), self.dtype)
        body["x"], body["y"], body["z"] = pts[keep, 0], pts[keep, 1], pts[keep, 2]
        body["object_id"] = ids[keep]
        if "scan" in self.dtype.names:
            body["scan"] = scan
        self._file.seek(0, os.SEEK_END)
        body.tofile(self._file)
        self.count += len(body)
        return len(body)

    def flush(self) -> None:
        """Patches the count into the header: partial_path is now a complete, valid PLY."""
        self._file.seek(0)
        self._file.write(self._header())
        self._file.flush()

    def sync(self) -> tuple:
        """Flushes and syncs; returns what reopen() needs to go on from exactly here."""
        self.flush()
        os.fsync(self._file.fileno())
        self._file.seek(0, os.SEEK_END)
        return (self.partial_path.name, self.count, self._file.tell(),
                "scan" in self.dtype.names, self._comment, self.voxel)

    @classmethod
    def reopen(cls, path: str | os.PathLike, partial: str, count: int, length: int,
               scans: bool, comment: str, voxel: float = 0.0) -> CloudWriter:
        """The writer of a resumed mission, cut back to the `count` points it held at the
        checkpoint. A cloud that was already put into place (the mission stopped by an
        error after the checkpoint) is taken back first (a LAZ decoded into the journal:
        its coordinates come back within LAZ's 0.1 mm, and encode to the same counts)."""
        path = Path(path)
        partial_path = path.parent / partial
        writer = cls.__new__(cls)
        writer.path, writer.partial_path = path, partial_path
        writer.dtype = PLY_SCAN_DTYPE if scans else PLY_DTYPE
        writer._comment, writer.count = comment, int(count)
        writer.voxel, writer.progress = float(voxel), True
        if not partial_path.is_file() and path.is_file():
            if path.suffix.lower() == ".laz":
                writer._take_back_laz()
            else:
                os.replace(path, partial_path)
        size = partial_path.stat().st_size if partial_path.is_file() else -1
        if size < length:
            raise InputError(f"point cloud shorter than at the checkpoint ({max(size, 0)} of "
                             f"{length} bytes): cannot resume", path=path)
        writer._file = open(partial_path, "r+b")  # noqa: SIM115 - held open, as __init__'s
        writer._file.truncate(length)
        writer.flush()
        return writer

    def _take_back_laz(self) -> None:
        """Decodes the finished LAZ into the PLY journal (synced), then removes the LAZ."""
        with atomic_path(self.partial_path) as tmp, open(tmp, "wb") as f:
            f.write(self._header())  # fixed length; reopen cuts the body back to the checkpoint
            for xyz, ids, scan in laz.iter_laz(self.path):
                body = np.empty(len(xyz), self.dtype)
                body["x"], body["y"], body["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
                body["object_id"] = NO_OBJECT if ids is None else ids
                if "scan" in self.dtype.names:
                    body["scan"] = -1 if scan is None else scan
                body.tofile(f)
            f.flush()
            os.fsync(f.fileno())
        self.path.unlink()

    def _chunks(self):
        """The journal's rows, laz.CHUNK at a time (read, not memory-mapped: a mapped
        5 GB file would count in the process' resident memory)."""
        with open(self.partial_path, "rb") as f:
            f.seek(len(self._header()))
            left = self.count
            while left > 0:
                rows = np.fromfile(f, self.dtype, count=min(left, laz.CHUNK))
                if len(rows) == 0:
                    raise InputError(f"cloud journal shorter than its {self.count} points",
                                     path=self.partial_path)
                left -= len(rows)
                yield rows

    def close(self) -> Path:
        """Finalises: the cloud appears at `path` whole, in one rename."""
        if not self._file.closed:
            self.flush()
            self._file.close()
            if self.path.suffix.lower() == ".laz":
                with atomic_path(self.path) as tmp:
                    laz.write_laz(tmp, self._chunks(), self.count, "scan" in self.dtype.names,
                                  self._comment, self.progress, label=self.path.name)
                self.partial_path.unlink()
            else:
                os.replace(self.partial_path, self.path)
        return self.path

    def abort(self) -> None:
        """Drops what was written; an existing file at `path` stays as it was."""
        if not self._file.closed:
            self._file.close()
        self.partial_path.unlink(missing_ok=True)
