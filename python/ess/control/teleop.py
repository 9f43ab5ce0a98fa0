"""Game-pad mapping (thesis §3.5.2, Fig. 3.9): sensor_msgs/Joy arrays -> teleop commands.

RT is the safety: A (scan finished), B (resume), X (home and pause), Y (scan here) and Start
(clear the local map) count only while RT is held, and only on the press (a held button is
one command). LT and the bumpers are not gated: a stop must never need two hands, and
driving is what a bumper is for. LT stops the robot and keeps it in teleop while held; LB or
RB held with the left stick drives it, above autonomy; letting go of them stops the robot
and hands it back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ess.config import TeleopConfig
from ess.control.interfaces import Joy

GATED = ("a", "b", "x", "y", "start")  # the buttons RT gates


class JoyError(ValueError):
    """A Joy message that does not fit the configured layout."""


@dataclass
class TeleopCommand:
    """What the operator asks for in one Joy message."""

    pressed: frozenset[str] = frozenset()  # gated buttons pressed now: 'a', 'b', ... 'start'
    stop_held: bool = False  # LT held
    drive: tuple[float, float] | None = None  # (m/s, rad/s) while a bumper is held
    released: bool = False  # LT and bumpers all let go now: back to autonomy

    @property
    def manual(self) -> bool:
        """The operator has the robot (LT or a bumper held)."""
        return self.stop_held or self.drive is not None


class Teleop:
    """Turns successive Joy messages into commands; remembers the last one for presses."""

    def __init__(self, config: TeleopConfig):
        self.config = config
        self._buttons = {name: getattr(config, f"button_{name}")
                         for name in ("a", "b", "x", "y", "lb", "rb", "start")}
        self._axes = {name: getattr(config, f"axis_{name}")
                      for name in ("lt", "rt", "linear", "angular")}
        self._held: set[str] = set()
        self._manual = False

    def _check(self, joy: Joy) -> None:
        for kind, indices, values in (("button", self._buttons, joy.buttons),
                                      ("axis", self._axes, joy.axes)):
            name = max(indices, key=indices.get)  # the highest index the layout needs
            if indices[name] >= len(values):
                raise JoyError(f"Joy message has {len(values)} {kind} values, but "
                               f"teleop.{kind}_{name} is {indices[name]} (check the pad "
                               f"layout in the teleop config)")
        bad = [v for v in joy.axes if not math.isfinite(v)]
        if bad:
            raise JoyError(f"Joy message has non-finite axes: {bad}")

    def _stick(self, value: float) -> float:
        dead = self.config.stick_deadzone
        return 0.0 if abs(value) <= dead else max(-1.0, min(1.0, value))

    def update(self, joy: Joy | None) -> TeleopCommand:
        """The command of this message (None: no pad, nothing held). Raises JoyError for a
        message shorter than the configured layout; the remembered state stays as it was."""
        if joy is None:
            held: set[str] = set()
        else:
            self._check(joy)
            held = {name for name, i in self._buttons.items() if joy.buttons[i]}
            threshold = self.config.trigger_held_below
            held |= {name for name in ("lt", "rt") if joy.axes[self._axes[name]] < threshold}
        presses = held - self._held
        self._held = held
        pressed = frozenset(b for b in GATED if b in presses and "rt" in held)
        drive = None
        if joy is not None and held & {"lb", "rb"}:
            c = self.config
            drive = (self._stick(joy.axes[self._axes["linear"]]) * c.max_linear_m_s,
                     self._stick(joy.axes[self._axes["angular"]]) *
                     math.radians(c.max_angular_deg_s))
        command = TeleopCommand(pressed, "lt" in held, drive)
        command.released = self._manual and not command.manual
        self._manual = command.manual
        return command

    def joy_of(self, held: set[str], linear: float = 0.0, angular: float = 0.0) -> Joy:
        """The Joy message of a pad with `held` buttons/triggers and the left stick at
        (linear, angular) in [-1, 1]: what a scripted operator sends."""
        unknown = set(held) - set(self._buttons) - {"lt", "rt"}
        if unknown:
            raise ValueError(f"unknown buttons {sorted(unknown)}; known: "
                             f"{', '.join(sorted(set(self._buttons) | {'lt', 'rt'}))}")
        buttons = [0] * (max(self._buttons.values()) + 1)
        axes = [0.0] * (max(self._axes.values()) + 1)
        for name, i in self._buttons.items():
            buttons[i] = int(name in held)
        for name in ("lt", "rt"):
            axes[self._axes[name]] = -1.0 if name in held else 1.0
        axes[self._axes["linear"]], axes[self._axes["angular"]] = float(linear), float(angular)
        return Joy(axes, buttons)
