"""Point-cloud files of the simulator and the robot: an incremental cloud writer (downsampling
lives in ess.pointcloud, shared with the NBS phase).

`CloudWriter` appends clouds scan after scan to a hidden file beside its target (tls.laz,
lidar.laz of a mission; or .ply, the format of the target's suffix). Each point holds x, y, z,
its object id and, with `scans=True`, the 0-based index of the TLS scan it came from (the
evaluation scores the first k scans of a mission, §4.3). With `voxel` > 0 each appended
cloud (one scan) is thinned to its first point per voxel of that edge, with that point's
object id and scan. The hidden file is a valid cloud after every flush and is what a resumed
mission cuts back (sync/reopen):
- a .laz target grows as a LAZ file (ess.sim.laz_append): the points are compressed as they
  arrive, so there is no uncompressed copy to convert after the last scan;
- a .ply target grows as a PLY in the reference cloud's format (float x, y, z, int
  object_id[, int scan], so `ess.world.reference.read_ply` reads it).

`close()` puts the target in place in one rename; it never exists half-written.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from ess.errors import InputError
from ess.fileio import Transactional
from ess.pointcloud import finite_rows, first_per_voxel
from ess.sim import laz
from ess.sim.laz_append import LazAppendFile
from ess.world.reference import PLY_DTYPE, PLY_SCAN_DTYPE, read_scans_ply

NO_OBJECT = np.iinfo(np.int32).min  # object id of a point that belongs to no known object
_COUNT_DIGITS = 20  # room in the header for any int64 count
_ROWS = 1 << 18  # rows written at a time: ~25 MB of temporaries, LAZ's included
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


class _PlyJournal:
    """The growing body of a .ply target: a PLY file whose header has a fixed length (a
    padding comment absorbs the digits of the count), so flush() patches the count in place
    and the file is a valid PLY after every flush; a resume cuts its body back."""

    def __init__(self, path: Path, dtype: np.dtype, comment: str, count: int = 0,
                 file=None):
        self.path, self.dtype, self.comment, self.count = path, dtype, comment, int(count)
        self._file = file
        if file is None:
            self._file = open(path, "w+b")  # noqa: SIM115 - held open until finish()
            self._file.write(self._header())

    def _header(self) -> bytes:
        n = str(self.count)
        return ("ply\nformat binary_little_endian 1.0\n"
                f"comment {self.comment}\n"
                f"comment object_id >= 0: row of objects.csv, < 0: shell, {NO_OBJECT}: none\n"
                f"comment {' ' * (_COUNT_DIGITS - len(n))}\n"  # keeps the header's length
                f"element vertex {n}\n"
                "property float x\nproperty float y\nproperty float z\nproperty int object_id\n"
                + "property int scan\n" * ("scan" in self.dtype.names) +
                "end_header\n").encode("ascii")

    def append(self, rows: np.ndarray) -> None:
        self._file.seek(0, os.SEEK_END)
        rows.tofile(self._file)
        self.count += len(rows)

    def flush(self) -> None:
        self._file.seek(0)
        self._file.write(self._header())
        self._file.flush()

    def sync(self) -> int:
        """Flushes and syncs; returns the file's length (what restore() cuts it back to)."""
        self.flush()
        os.fsync(self._file.fileno())
        return self._file.seek(0, os.SEEK_END)

    @classmethod
    def restore(cls, path: Path, length: int, dtype: np.dtype, comment: str,
                count: int) -> _PlyJournal:
        size = path.stat().st_size if path.is_file() else -1
        if size < length:
            raise InputError(f"point cloud shorter than at the checkpoint ({max(size, 0)} of "
                             f"{length} bytes): cannot resume", path=path)
        journal = cls(path, dtype, comment, count, open(path, "r+b"))  # noqa: SIM115
        journal._file.truncate(length)
        journal.flush()
        return journal

    def finish(self) -> None:
        self.flush()
        self._file.close()

    def drop(self) -> None:
        self._file.close()


class CloudWriter(Transactional):
    """Appends clouds to `path` (.laz or .ply; written under a hidden name, put into place by
    close()); `voxel` > 0 thins each appended cloud to its first point per voxel."""

    def __init__(self, path: str | os.PathLike, comment: str = "ESS simulated cloud",
                 scans: bool = False, voxel: float = 0.0):
        self.path = Path(path)
        if self.path.suffix.lower() not in FORMATS:
            raise ValueError(f"{self.path}: a cloud is written as {' or '.join(FORMATS)}")
        if not voxel >= 0:
            raise ValueError(f"voxel must be >= 0 m (0: every point), got {voxel}")
        self.dtype = PLY_SCAN_DTYPE if scans else PLY_DTYPE
        self.voxel = float(voxel)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".partial",
                                   dir=self.path.parent)
        os.close(fd)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # an ordinary file once renamed, not mkstemp's 0600
        self.partial_path = Path(tmp)
        self._comment = " ".join(comment.split())  # one header line
        if self._laz:
            self._body = LazAppendFile(self.partial_path, scans, self._comment)
        else:
            self._body = _PlyJournal(self.partial_path, self.dtype, self._comment)
        self._closed = False

    @property
    def _laz(self) -> bool:
        return self.path.suffix.lower() == ".laz"

    @property
    def count(self) -> int:
        """Points written so far."""
        return self._body.count

    def append(self, points: np.ndarray, object_ids: np.ndarray | None = None,
               scan: int = -1) -> int:
        """Writes the finite points (ids default to NO_OBJECT; `scan` is stored only by a
        writer made with scans=True), thinned to the writer's voxel; returns how many were
        written."""
        if self._closed:
            raise ValueError(f"{self.path}: the writer is closed")
        pts = np.asarray(points).reshape(-1, 3)  # float64 or float32: stored as float32
        ids = (np.full(len(pts), NO_OBJECT, np.int32) if object_ids is None
               else np.asarray(object_ids).reshape(-1))
        if len(ids) != len(pts):
            raise ValueError(f"{len(pts)} points but {len(ids)} object ids")
        if self.voxel > 0:  # first point per voxel, kept in the order they were measured
            keep = first_per_voxel(pts, self.voxel)
        else:
            finite = finite_rows(pts)
            keep = None if finite.all() else np.flatnonzero(finite)
        n = len(pts) if keep is None else len(keep)
        for at in range(0, n, _ROWS):  # a chunk at a time: a whole TLS scan's rows and its
            rows = slice(at, at + _ROWS)  # float64 copy would be 300 MB more at the peak
            got = pts[rows] if keep is None else pts[keep[rows]]
            body = np.empty(len(got), self.dtype)
            body["x"], body["y"], body["z"] = got[:, 0], got[:, 1], got[:, 2]
            body["object_id"] = ids[rows] if keep is None else ids[keep[rows]]
            if "scan" in self.dtype.names:
                body["scan"] = scan
            self._body.append(body)
        return n

    def flush(self) -> None:
        """partial_path is now a complete, valid cloud of every point appended."""
        self._body.flush()

    def sync(self) -> tuple:
        """Flushes and syncs; returns what reopen() needs to go on from exactly here."""
        return (self.partial_path.name, self.count, self._body.sync(),
                "scan" in self.dtype.names, self._comment, self.voxel)

    @classmethod
    def reopen(cls, path: str | os.PathLike, partial: str, count: int, body_state,
               scans: bool, comment: str, voxel: float = 0.0) -> CloudWriter:
        """The writer of a resumed mission, cut back to the `count` points it held at the
        checkpoint. A cloud that was already put into place (the mission stopped by an
        error after the checkpoint) is taken back first."""
        writer = cls.__new__(cls)
        writer.path = Path(path)
        writer.partial_path = writer.path.parent / partial
        writer.dtype = PLY_SCAN_DTYPE if scans else PLY_DTYPE
        writer._comment, writer.voxel, writer._closed = comment, float(voxel), False
        if not writer.partial_path.is_file() and writer.path.is_file():
            os.replace(writer.path, writer.partial_path)
        if writer._laz:
            writer._body = LazAppendFile.restore(writer.partial_path, body_state, scans,
                                                 comment)
        else:
            writer._body = _PlyJournal.restore(writer.partial_path, body_state, writer.dtype,
                                               comment, count)
        return writer

    def close(self) -> Path:
        """Finalises: the cloud appears at `path` whole, in one rename."""
        if not self._closed:
            self._closed = True
            self._body.finish()
            os.replace(self.partial_path, self.path)
        return self.path

    def abort(self) -> None:
        """Drops what was written; an existing file at `path` stays as it was."""
        if not self._closed:
            self._closed = True
            self._body.drop()
        self.partial_path.unlink(missing_ok=True)
