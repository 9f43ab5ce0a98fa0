"""Faults the simulated robot injects (`faults:` in the config; README "Faults").

`Faults` decides, from its own seeded Generator, which goal, scan and cloud a fault hits and
what the localisation error is at any time; ess.sim.sim_robot plays them:

- nav_abort: the navigation aborts a goal at a random point of its drive (FAILED);
- stuck: the robot stops at a random point of a drive for `for_s`; the stack reports it
  after robot.stuck_timeout_s (`reported`) or never (the controller's progress check must);
- blocked_goal: an object that is not in the twin stands on the goal from when it is sent
  (the LiDAR sees it, the navigation plans around it and cannot reach the goal);
- scan_hang: the TLS never reports the end of a scan (the controller's scan timeout);
- lidar_dropout: clouds that never arrive (per cloud, or windows of time);
- bad_points: clouds with extra NaN/Inf points;
- localisation: the believed pose drifts (x-y, z, yaw; capped) and jumps; the clouds are
  registered at it, goals are driven to where the robot believes they are;
- teleop: the operator takes the pad at random times (LT held, or a bumper and the stick).

Everything here is plain data (numbers, arrays, frozen dataclasses, the Generator), so a
mission that holds it can be pickled, and every draw depends on the seed only: the draws
for a goal, a scan or a cloud are made when it happens, in the order they happen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ess.config import FaultsConfig
from ess.sim.operator_script import JoyEvent


@dataclass(frozen=True)
class GoalFaults:
    """What befalls one goal (fractions of its drive, None: not this fault)."""

    number: int  # goals sent so far, this one included
    abort_at: float | None  # fraction of the drive where the navigation aborts it
    stuck_at: float | None  # fraction of the drive where the robot gets stuck
    blocked: bool  # an object stands on the goal


class Faults:
    """The faults of one mission (see the module doc)."""

    def __init__(self, config: FaultsConfig, rng: np.random.Generator, horizon_s: float):
        self.config, self.rng = config, rng
        self.goals = self.scans = self.clouds = 0
        loc = config.localisation
        self.drift_heading = float(rng.uniform(-math.pi, math.pi))
        headings = rng.uniform(-math.pi, math.pi, len(loc.jump_at_s))
        # (t, dx, dy, dz, dyaw) of every jump, in time order
        self.jumps = np.array([[t, loc.jump_xy_m * math.cos(h), loc.jump_xy_m * math.sin(h),
                                loc.jump_z_m, math.radians(loc.jump_yaw_deg)]
                               for t, h in zip(loc.jump_at_s, headings)]).reshape(-1, 5)
        self.teleop_events = self._teleop_events(horizon_s)
        self.schedule = self._schedule()  # (t, kind, fields) of the faults at fixed times

    # --- per goal, scan and cloud -------------------------------------------------------
    def on_goal(self) -> GoalFaults:
        """The faults of the goal being sent now."""
        self.goals += 1
        n, c = self.goals, self.config
        u = self.rng.random(5)
        abort = u[0] < c.nav_abort.probability or n in c.nav_abort.goals
        stuck = u[1] < c.stuck.probability or n in c.stuck.goals
        blocked = bool(u[2] < c.blocked_goal.probability or n in c.blocked_goal.goals)
        return GoalFaults(n, float(u[3]) if abort else None, float(u[4]) if stuck else None,
                          blocked)

    def on_scan(self) -> bool:
        """Whether the scan being started now hangs (never reports its end)."""
        self.scans += 1
        c = self.config.scan_hang
        return bool(self.rng.random() < c.probability or self.scans in c.scans)

    def on_cloud(self, t: float) -> tuple[str | None, bool]:
        """(why the cloud taken at t is lost: 'window' or 'random', or None; whether it
        carries NaN/Inf points)."""
        self.clouds += 1
        u = self.rng.random(2)
        drop = self.config.lidar_dropout
        lost = None
        if any(a <= t < a + drop.for_s for a in drop.at_s):
            lost = "window"
        elif u[0] < drop.probability:
            lost = "random"
        return lost, bool(u[1] < self.config.bad_points.probability)

    def bad_points(self, n: int) -> np.ndarray:
        """(n, 3) points that are not finite: NaN, +Inf or -Inf in one or all coordinates,
        as drivers send no-return pixels and as a corrupted packet reads."""
        values = np.array([np.nan, np.inf, -np.inf])
        out = self.rng.normal(0.0, 10.0, (n, 3))
        which = self.rng.integers(0, 3, n)
        column = self.rng.integers(0, 4, n)  # 3: all three coordinates
        rows = np.arange(n)
        one = column < 3
        out[rows[one], column[one]] = values[which[one]]
        out[rows[~one]] = values[which[~one], None]
        return out

    # --- the localisation error ---------------------------------------------------------
    def pose_offset(self, t: float) -> np.ndarray:
        """(dx, dy, dz, dyaw): believed minus true pose at time t (yaw in radians)."""
        loc = self.config.localisation
        minutes = t / 60.0
        xy = min(loc.drift_xy_m_per_min * minutes, loc.max_drift_xy_m)
        z = float(np.clip(loc.drift_z_m_per_min * minutes, -loc.max_drift_z_m,
                          loc.max_drift_z_m))
        yaw = math.radians(float(np.clip(loc.drift_yaw_deg_per_min * minutes,
                                         -loc.max_drift_yaw_deg, loc.max_drift_yaw_deg)))
        out = np.array([xy * math.cos(self.drift_heading), xy * math.sin(self.drift_heading),
                        z, yaw])
        if len(self.jumps):
            out += self.jumps[self.jumps[:, 0] <= t, 1:].sum(axis=0)
        return out

    # --- scheduled faults: jumps, teleop, drop-out windows ------------------------------
    def _teleop_events(self, horizon_s: float) -> list[JoyEvent]:
        c = self.config.teleop
        times = list(c.at_s)
        if c.per_hour > 0:  # a Poisson process up to the horizon
            t = 0.0
            while True:
                t += float(self.rng.exponential(3600.0 / c.per_hour))
                if t > horizon_s:
                    break
                times.append(t)
        events = []
        for t in sorted(times):
            u, forward, turn = self.rng.random(3)
            if u < c.drive_share:  # a bumper and the stick: the operator drives it
                events.append(JoyEvent(t, frozenset({"lb"}), c.for_s,
                                       (0.3 + 0.7 * float(forward), float(turn) - 0.5)))
            else:  # LT held: stop and stand
                events.append(JoyEvent(t, frozenset({"lt"}), c.for_s))
        return events

    def _schedule(self) -> list[tuple[float, str, dict]]:
        """(t, kind, fields) of every fault that happens at a fixed time, in time order."""
        loc = self.config.localisation
        out = [(float(j[0]), "localisation_jump",
                {"dx": j[1], "dy": j[2], "dz": j[3], "dyaw_deg": math.degrees(j[4])})
               for j in self.jumps]
        out += [(e.t, "teleop", {"hold": sorted(e.held), "for_s": e.duration_s,
                                 "stick": list(e.stick)}) for e in self.teleop_events]
        drop = self.config.lidar_dropout
        out += [(a, "lidar_dropout", {"window": True, "for_s": drop.for_s}) for a in drop.at_s]
        drift = {k: getattr(loc, k) for k in ("drift_xy_m_per_min", "drift_z_m_per_min",
                                              "drift_yaw_deg_per_min") if getattr(loc, k)}
        if drift:
            out.append((0.0, "localisation_drift",
                        {**drift, "heading_deg": math.degrees(self.drift_heading),
                         "max_xy_m": loc.max_drift_xy_m, "max_z_m": loc.max_drift_z_m,
                         "max_yaw_deg": loc.max_drift_yaw_deg}))
        return sorted(out, key=lambda e: e[0])

    def next_time(self, now: float) -> float:
        """The next scheduled fault (or the end of a teleop event) after now; inf: none."""
        times = [e[0] for e in self.schedule if e[0] > now]
        times += [e.end for e in self.teleop_events if e.end > now]
        return min(times, default=math.inf)

    def due(self, after: float, until: float) -> list[tuple[float, str, dict]]:
        """The scheduled faults in (after, until]."""
        return [e for e in self.schedule if after < e[0] <= until]
