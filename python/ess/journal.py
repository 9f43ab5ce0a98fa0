"""The mission journal: one JSON object per line, appended and flushed as things happen, so
a mission that dies leaves a readable record up to its last event."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import numpy as np

from ess.errors import InputError


def _plain(value):
    """numpy scalars and arrays as plain JSON values."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


# The kill tests' hook (tests/python/test_resume.py): ESS_KILL_AFTER_EVENT=N[:INT] makes the
# process kill itself (SIGKILL, or SIGINT as Ctrl-C) right after the journal's N-th event
# (0-based, `resume` lines not counted) is on disk: a kill at an exact phase of the mission.
KILL_AFTER_EVENT = "ESS_KILL_AFTER_EVENT"


def _kill_point() -> tuple[int, int] | None:
    spec = os.environ.get(KILL_AFTER_EVENT)
    if not spec:
        return None
    n, _, how = spec.partition(":")
    return int(n), signal.SIGINT if how == "INT" else signal.SIGKILL


class Journal:
    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._kill = _kill_point()
        if self._kill is not None:
            self._events = sum(e["event"] != "resume" for e in read_journal(self.path)) \
                if self.path.is_file() else 0
        self._file = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 - held open

    def write(self, event: str, **fields) -> dict:
        record = {"event": event, **{k: _plain(v) for k, v in fields.items()}}
        self._file.write(json.dumps(record) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())
        if self._kill is not None and event != "resume":
            self._events += 1
            if self._events == self._kill[0] + 1:
                os.kill(os.getpid(), self._kill[1])
        return record

    def sync(self) -> int:
        """The journal's length in bytes, all of it on disk (for a checkpoint)."""
        self._file.flush()
        os.fsync(self._file.fileno())
        return self._file.tell()

    @classmethod
    def reopen(cls, path: str | os.PathLike, length: int) -> Journal:
        """The journal of a resumed mission: cut back to `length` bytes (the events after
        the checkpoint are written again by the resumed run), then appended to."""
        path = Path(path)
        size = path.stat().st_size if path.is_file() else -1
        if size < length:
            raise InputError(f"journal shorter than at the checkpoint ({max(size, 0)} of "
                             f"{length} bytes): cannot resume", path=path)
        os.truncate(path, length)
        return cls(path)

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_journal(path: str | os.PathLike) -> list[dict]:
    """All complete events (a last line cut off by a crash is skipped)."""
    events = []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        try:
            events.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return events
