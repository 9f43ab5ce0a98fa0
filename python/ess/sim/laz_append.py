"""A LAZ file that grows cloud by cloud during a mission: tls.laz and lidar.laz are
compressed as the points arrive, so no uncompressed journal (5 GB at the thesis density)
is written, read back and converted after the last scan.

The file is a valid LAZ after every flush(): laspy's LAZ appender opens it, seeks to the
start of its last chunk, decompresses that chunk (< 50 000 points), compresses it again
followed by the new points, and writes the chunk table and the header at close. So an
append never changes the bytes before the last chunk's start, E.

That is what a resumed mission relies on. sync() (at a checkpoint) records two byte ranges:
- the head: the LAS header, its VLRs and the offset to the chunk table;
- the tail: from E to the end, i.e. the last chunk and the chunk table.

Both are small (at most one chunk, about 220 kB). restore() truncates the file at E and
writes both ranges back, which gives the file byte for byte as it was at the checkpoint,
even after a kill in the middle of a later append.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import laspy
import lazrs
import numpy as np

from ess.errors import InputError
from ess.sim import laz

_BACKEND = laspy.LazBackend.LazrsParallel  # both cores compress (0.8 s per 7 M points)
_BATCH = 1 << 19  # rows compressed at once: one LiDAR cloud (~50 k points) alone took 15 ms
#   on one core; half a million rows run in parallel, with ~40 MB of temporaries


class LazAppendFile:
    """The points of `path`, appended as structured rows (x, y, z, object_id[, scan])."""

    def __init__(self, path: str | os.PathLike, scans: bool, comment: str, count: int = 0):
        self.path, self.scans, self.comment = Path(path), scans, comment
        self.count = int(count)  # points in the file, also those waiting or not flushed yet
        self._out = None  # the open laspy writer or appender, between flushes
        self._waiting: list[np.ndarray] = []  # rows not compressed yet (fewer than _BATCH)
        self._metres = None  # a new file's offset: from its first cloud, however batched

    def append(self, rows: np.ndarray) -> None:
        """Adds the rows (finite); they are compressed _BATCH at a time, or at flush()."""
        if self.count == 0 and len(rows):
            self._metres = laz.first_metres(rows)
        if len(rows):
            self._waiting.append(rows)
        self.count += len(rows)
        if sum(map(len, self._waiting)) >= _BATCH:
            self._compress()

    def _compress(self) -> None:
        if not self._waiting:
            return
        rows = np.concatenate(self._waiting)
        self._waiting = []
        if self._out is None:
            self._open()
        header = self._out.header
        record = laz.point_record(header, rows, laz.metres_of(header.offsets))
        if isinstance(self._out, laspy.LasWriter):
            self._out.write_points(record)
        else:
            self._out.append_points(record)

    def _open(self) -> None:
        if self.path.stat().st_size == 0:
            header = laz.new_header(laz.offset_for(self._metres), self.scans, self.comment)
            self._out = laspy.open(self.path, mode="w", header=header, do_compress=True,
                                   laz_backend=_BACKEND)
        else:
            self._out = laspy.open(self.path, mode="a", laz_backend=_BACKEND)

    def flush(self) -> None:
        """Writes the chunk table and the header: the file is a complete LAZ now."""
        self._compress()
        if self._out is not None:
            out, self._out = self._out, None
            out.close()

    def sync(self) -> tuple[int, int, bytes, bytes]:
        """Flushes and syncs; returns what restore() needs: (count, E, head, tail)."""
        self.flush()
        with open(self.path, "rb") as f:
            os.fsync(f.fileno())
            if self.count == 0:
                return 0, 0, b"", b""
            header = laspy.LasHeader.read_from(f)
            start = header.offset_to_point_data
            vlr = lazrs.LazVlr(header.vlrs.get("LasZipVlr")[0].record_data)
            f.seek(start)
            sizes = [size for _, size in lazrs.read_chunk_table(f, vlr)]
            last = start + 8 + sum(sizes[:-1])  # E: the last chunk's first byte
            f.seek(0)
            head = f.read(start + 8)
            f.seek(last)
            return self.count, last, head, f.read()

    @classmethod
    def restore(cls, path: str | os.PathLike, state: tuple[int, int, bytes, bytes],
                scans: bool, comment: str) -> LazAppendFile:
        """The file `path` as it was at the sync() that returned `state`."""
        count, last, head, tail = state
        path = Path(path)
        size = path.stat().st_size if path.is_file() else -1
        if size < last or size < 0:
            raise InputError(f"point cloud shorter than at the checkpoint ({max(size, 0)} of "
                             f"at least {last} bytes): cannot resume", path=path)
        with open(path, "r+b") as f:
            f.truncate(last)
            f.seek(last)
            f.write(tail)
            f.seek(0)
            f.write(head)
            f.flush()
            os.fsync(f.fileno())
        return cls(path, scans, comment, count)

    def finish(self) -> None:
        """Flushes; a file that never got a point becomes a valid, empty LAZ."""
        self.flush()
        if self.count == 0:
            header = laz.new_header(laz.offset_for(np.zeros(3)), self.scans, self.comment)
            with laspy.open(self.path, mode="w", header=header, do_compress=True,
                            laz_backend=_BACKEND):
                pass
        with open(self.path, "rb") as f:
            os.fsync(f.fileno())

    def drop(self) -> None:
        """Closes the file without caring what it holds (it is removed next)."""
        self._waiting = []
        if self._out is not None:
            out, self._out = self._out, None
            with contextlib.suppress(*laz.ERRORS):
                out.close()
