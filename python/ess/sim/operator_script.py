"""A scripted operator for simulated missions (`ess simulate --joy-script FILE`).

The file is a YAML list of timed game-pad events on the mission clock:

    - {t: 300, hold: [LT], for: 20}              # LT held 20 s: stop, teleop, release
    - {t: 400, hold: [LB], for: 5, stick: [0.6, 0.0]}   # drive forward at 60 % for 5 s
    - {t: 900, hold: [RT, X]}                    # RT+X: home and pause
    - {t: 1500, hold: [RT, B]}                   # RT+B: resume

`hold` names buttons and triggers (A, B, X, Y, LB, RB, START, LT, RT), `for` how long they
are held (default 0.5 s: a press), `stick` the left stick (forward, left) in [-1, 1] while
they are held. The operator sends what a pad would: sensor_msgs/Joy-shaped arrays in the
configured layout, so the controller reads them exactly as it reads a real pad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ess.control.interfaces import Joy
from ess.control.teleop import Teleop
from ess.errors import InputError
from ess.yaml_input import read_yaml

NAMES = ("a", "b", "x", "y", "lb", "rb", "start", "lt", "rt")
PRESS_S = 0.5


@dataclass(frozen=True)
class JoyEvent:
    t: float
    held: frozenset[str]
    duration_s: float = PRESS_S
    stick: tuple[float, float] = (0.0, 0.0)

    @property
    def end(self) -> float:
        return self.t + self.duration_s


def _number(value, path, field: str, low: float, high: float = math.inf) -> float:
    if (isinstance(value, bool) or not isinstance(value, (int, float))
            or not math.isfinite(value) or not low <= value <= high):
        raise InputError(f"expected a number in [{low:g}, {high:g}], got {value!r}", path=path,
                         field=field)
    return float(value)


def load_joy_script(path) -> list[JoyEvent]:
    """The events of a joy script file, checked (InputError naming the entry and field)."""
    path = Path(path)
    data = read_yaml(path, "joy script")
    if not isinstance(data, list):
        raise InputError("expected a list of events {t, hold, for, stick}", path=path)
    events = []
    for i, entry in enumerate(data):
        where = f"event {i + 1}"
        if not isinstance(entry, dict):
            raise InputError("expected a mapping {t, hold, for, stick}", path=path, field=where)
        unknown = set(entry) - {"t", "hold", "for", "stick"}
        if unknown:
            raise InputError(f"unknown keys {sorted(unknown)}; valid: t, hold, for, stick",
                             path=path, field=where)
        t = _number(entry.get("t"), path, f"{where}.t", 0.0)
        hold = entry.get("hold", [])
        if not isinstance(hold, list) or not all(isinstance(b, str) for b in hold):
            raise InputError("expected a list of button names", path=path, field=f"{where}.hold")
        held = frozenset(b.lower() for b in hold)
        if held - set(NAMES):
            raise InputError(f"unknown buttons {sorted(held - set(NAMES))}; valid: "
                             f"{', '.join(n.upper() for n in NAMES)}", path=path,
                             field=f"{where}.hold")
        duration = _number(entry.get("for", PRESS_S), path, f"{where}.for", 0.0)
        stick = entry.get("stick", [0.0, 0.0])
        if not isinstance(stick, list) or len(stick) != 2:
            raise InputError("expected [forward, left]", path=path, field=f"{where}.stick")
        stick = tuple(_number(v, path, f"{where}.stick", -1.0, 1.0) for v in stick)
        events.append(JoyEvent(t, held, duration, stick))
    return sorted(events, key=lambda e: e.t)


class ScriptedOperator:
    """The pad's state at the simulated time: every event active then, held together."""

    def __init__(self, events: list[JoyEvent], teleop: Teleop, clock):
        self.events, self.teleop, self.clock = list(events), teleop, clock

    def joy(self) -> Joy:
        now = self.clock.now()
        active = [e for e in self.events if e.t <= now < e.end]
        held = set().union(*(e.held for e in active)) if active else set()
        linear = sum(e.stick[0] for e in active)
        angular = sum(e.stick[1] for e in active)
        return self.teleop.joy_of(held, max(-1.0, min(1.0, linear)),
                                  max(-1.0, min(1.0, angular)))

    def next_change(self, now: float) -> float:
        """The next time the pad's state changes (a press or a release), inf when none."""
        times = [t for e in self.events for t in (e.t, e.end) if t > now]
        return min(times, default=math.inf)
