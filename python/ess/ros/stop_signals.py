"""SIGINT and SIGTERM as a flag the loops poll: they stop the robot and write everything,
instead of dying inside a callback (rclpy's own handlers are turned off)."""

from __future__ import annotations

import signal


class StopSignals:
    def __init__(self):
        self.caught: str | None = None
        self._old = {s: signal.signal(s, self._catch) for s in (signal.SIGINT, signal.SIGTERM)}

    def _catch(self, signum, frame) -> None:
        self.caught = signal.Signals(signum).name

    def restore(self) -> None:
        for s, handler in self._old.items():
            signal.signal(s, handler)
