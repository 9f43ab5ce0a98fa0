"""Point-cloud files of the simulator: an incremental PLY writer (downsampling lives in
ess.pointcloud, shared with the NBS phase).

`PlyWriter` appends clouds scan after scan to a hidden file beside the target (lidar.ply,
tls.ply of a mission) in the reference cloud's format (float x, y, z, int object_id, so
`ess.world.reference.read_ply` reads it), with `scans=True` one more `int scan` property (the
0-based index of the TLS scan a point came from: the evaluation scores the first k scans of a
mission, §4.3), and renames it into place on `close()`: the target
never exists half-written. The header has a fixed length (a padding comment absorbs the digits
of the count), so `flush()` patches the count in place and the hidden file is a valid PLY
after every flush.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from ess.errors import InputError
from ess.fileio import Transactional
from ess.world.reference import PLY_DTYPE, PLY_SCAN_DTYPE

NO_OBJECT = np.iinfo(np.int32).min  # object id of a point that belongs to no known object
_COUNT_DIGITS = 20  # room in the header for any int64 count


class PlyWriter(Transactional):
    """Appends clouds to `path` (written under a hidden name, renamed into place by close())."""

    def __init__(self, path: str | os.PathLike, comment: str = "ESS simulated cloud",
                 scans: bool = False):
        self.path = Path(path)
        self.dtype = PLY_SCAN_DTYPE if scans else PLY_DTYPE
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
        writer made with scans=True); returns how many were written."""
        if self._file.closed:
            raise ValueError(f"{self.path}: the writer is closed")
        pts = np.asarray(points, np.float64).reshape(-1, 3)
        ids = (np.full(len(pts), NO_OBJECT, np.int32) if object_ids is None
               else np.asarray(object_ids).reshape(-1))
        if len(ids) != len(pts):
            raise ValueError(f"{len(pts)} points but {len(ids)} object ids")
        ok = np.isfinite(pts).all(axis=1)
        body = np.empty(int(ok.sum()), self.dtype)
        body["x"], body["y"], body["z"] = pts[ok, 0], pts[ok, 1], pts[ok, 2]
        body["object_id"] = ids[ok]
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
                "scan" in self.dtype.names, self._comment)

    @classmethod
    def reopen(cls, path: str | os.PathLike, partial: str, count: int, length: int,
               scans: bool, comment: str) -> PlyWriter:
        """The writer of a resumed mission, cut back to the `count` points it held at the
        checkpoint. A cloud that was already renamed into place (the mission stopped by an
        error after the checkpoint) is taken back first."""
        path = Path(path)
        partial_path = path.parent / partial
        if not partial_path.is_file() and path.is_file():
            os.replace(path, partial_path)
        size = partial_path.stat().st_size if partial_path.is_file() else -1
        if size < length:
            raise InputError(f"point cloud shorter than at the checkpoint ({max(size, 0)} of "
                             f"{length} bytes): cannot resume", path=path)
        writer = cls.__new__(cls)
        writer.path, writer.partial_path = path, partial_path
        writer.dtype = PLY_SCAN_DTYPE if scans else PLY_DTYPE
        writer._comment, writer.count = comment, int(count)
        writer._file = open(partial_path, "r+b")  # noqa: SIM115 - held open, as __init__'s
        writer._file.truncate(length)
        writer.flush()
        return writer

    def close(self) -> Path:
        """Finalises: the cloud appears at `path` whole, in one rename."""
        if not self._file.closed:
            self.flush()
            self._file.close()
            os.replace(self.partial_path, self.path)
        return self.path

    def abort(self) -> None:
        """Drops what was written; an existing file at `path` stays as it was."""
        if not self._file.closed:
            self._file.close()
        self.partial_path.unlink(missing_ok=True)

