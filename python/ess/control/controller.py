"""The high-level robot controller: the state machine of thesis §3.5.1 (Fig. 3.8).

It runs a whole mission (the PK SPs in order, then NBS decisions) against the interfaces of
ess.control.interfaces, one non-blocking `step()` at a time, and writes every transition
with its cause to the journal. It knows neither the simulator nor ROS.

    IDLE --start--> SCANNING (the start is an SP) or READY_TO_MOVE
    SCANNING --scan finished--> READY_TO_MOVE (next SP, computed while the scan ran)
                              \\-> END_OF_EXPERIMENT (SP limit, time budget, NBS done)
             --scan timeout (control.scan_timeout_s: no end, no A)--> as if finished, or
                              END_OF_EXPERIMENT with control.on_scan_timeout: end
    READY_TO_MOVE --target confirmed--> MOVING;  --rejected--> STUCK
    MOVING --reached / reach timeout--> SCANNING;  --stuck reported--> STUCK
    STUCK --stop confirmed--> STOPPED --safe checkpoint confirmed--> GOING_BACK
    GOING_BACK --reached / timeout--> SCANNING
    END_OF_EXPERIMENT --at the start--> IDLE --started again (B)--> SCANNING / READY_TO_MOVE
    any --LT or a bumper held--> TELEOP --released--> the state it interrupted
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass

from ess.config import Config
from ess.control.interfaces import NavStatus, RobotInterfaces
from ess.control.teleop import JoyError, Teleop, TeleopCommand
from ess.planning.nbs import NbsPhase


class State(enum.Enum):
    IDLE = "IDLE"
    SCANNING = "SCANNING"
    READY_TO_MOVE = "READY_TO_MOVE"
    MOVING = "MOVING"
    STUCK = "STUCK"
    STOPPED = "STOPPED"
    GOING_BACK = "GOING_BACK"
    TELEOP = "TELEOP"
    END_OF_EXPERIMENT = "END_OF_EXPERIMENT"


@dataclass
class Target:
    """Where the robot is sent, and what for."""

    x: float
    y: float
    kind: str  # 'pk' | 'nbs' (an SP), 'return' (start, then decide again), 'start', 'checkpoint'
    gain: int = 0

    @property
    def xy(self) -> tuple[float, float]:
        return self.x, self.y


class Controller:
    """Fig. 3.8 over a robot's interfaces and an NbsPhase; see the module doc."""

    def __init__(self, robot: RobotInterfaces, phase: NbsPhase, config: Config, journal,
                 pk_sps=(), max_sps: int | None = None, time_budget_s: float | None = None):
        self.robot, self.phase, self.config, self.journal = robot, phase, config, journal
        self.control = config.control
        self.teleop = Teleop(config.teleop)
        self.pk = [(float(x), float(y)) for x, y in pk_sps]  # PK SPs not yet visited
        self.max_sps = config.nbs.max_sps if max_sps is None else int(max_sps)
        self.time_budget_s = config.nbs.time_budget_s if time_budget_s is None else time_budget_s
        self.state = State.IDLE
        self.target: Target | None = None  # where the robot is being sent
        self.next_target: Target | None = None  # planned during the scan
        self.over: str | None = None  # why the experiment ended
        self.paused = False
        self.scans = 0
        self.checkpoints: deque = deque(maxlen=self.control.checkpoints_kept)
        self.scan_phase = "PK"  # phase of the scan being taken
        self._interrupted: State | None = None  # what TELEOP interrupted
        self._entered = 0.0  # when the current state was entered
        self._scan_started = 0.0  # when the scan being taken was started
        self._cloud_t = -math.inf  # when the newest cloud was taken
        self._deadline = math.inf  # reach timeout of the current goal
        self._teleop_since = 0.0
        self._operator_a = False
        self._joy_error: str | None = None
        self._tried: set[tuple[float, float]] = set()  # checkpoints tried since the last stuck
        self._held = False  # paused by a service call: held as LT holds it
        self._progress = (math.inf, 0.0)  # (least distance remaining, when it was reached)

    # --- running --------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        """The experiment is over and the robot stands (IDLE)."""
        return self.state is State.IDLE and self.over is not None

    @property
    def next_deadline(self) -> float:
        """The next time a timeout of the controller fires (a simulator jumps to it)."""
        if self.state in (State.MOVING, State.GOING_BACK):  # or the feedback's stuck check
            return min(self._deadline, self._progress[1] + self.control.progress_timeout_s)
        if self.state in (State.READY_TO_MOVE, State.END_OF_EXPERIMENT):
            return self._deadline
        if self.state is State.STUCK:
            return self._entered + self.control.stop_timeout_s
        if self.state is State.SCANNING and self.control.scan_timeout_s is not None:
            return self._scan_started + self.control.scan_timeout_s
        return math.inf

    def start(self) -> None:
        """IDLE -> SCANNING when the start is an SP (or there is no plan), else -> READY."""
        self.journal.write("start", pk_sps=len(self.pk), total_sps=self.max_sps,
                           t=self.robot.clock.now())
        self._journal_parts(self.robot.clock.now())
        self._take_clouds()  # where it stands, before it scans there
        here = self._here()
        if self.pk and math.dist(self.pk[0], here) <= self.control.start_tolerance_m:
            self.pk.pop(0)  # the plan's first SP is the start (first: start)
            self._enter(State.SCANNING, "started; the start is the first SP", phase="PK")
        elif self.pk:
            self._send(Target(*self.pk.pop(0), "pk"), "started; the start is no SP")
        else:  # without prior knowledge: a first scan at the start (§3.4.1)
            self._enter(State.SCANNING, "started without a plan: first scan at the start",
                        phase="NBS")

    def step(self) -> None:
        """One tick: take the new clouds, the operator's input, then the state's rule."""
        now = self.robot.clock.now()
        self._take_clouds()
        self._operator(now)
        handler = getattr(self, f"_{self.state.value.lower()}")
        handler(now)

    # --- helpers --------------------------------------------------------------------------
    def _take_clouds(self) -> None:
        for cloud in self.robot.lidar.clouds():
            self.phase.add_cloud(cloud.points, cloud.sensor_pose)
            self._checkpoint(cloud.sensor_pose[:2])
            self._cloud_t = max(self._cloud_t, float(cloud.t))

    def _here(self) -> tuple[float, float]:
        """Believed position: the last cloud's (what the models were built from)."""
        pose = self.phase.last_pose
        if pose is None:
            pose = self.robot.localisation.pose()
        return float(pose[0]), float(pose[1])

    def _enter(self, state: State, cause: str, **extra) -> None:
        now = self.robot.clock.now()
        self.journal.write("state", t=now, **{"from": self.state.value}, to=state.value,
                           cause=cause)
        self.state, self._entered = state, now
        if state is State.SCANNING:
            self._begin_scan(now, extra.get("phase", "NBS" if not self.pk else "PK"))
        elif state is State.STUCK:
            self.robot.navigation.cancel()
        elif state is State.STOPPED:
            self._choose_checkpoint()
        elif state is State.END_OF_EXPERIMENT:
            self._go(Target(*self.phase.start_xy, "start"))

    def _go(self, target: Target) -> None:
        """Send a goal with its reach timeout."""
        self.target = target
        here = self._here()
        self._deadline = (self.robot.clock.now() + self.control.reach_timeout_s +
                          self.control.reach_timeout_per_m_s * math.dist(here, target.xy))
        self.robot.navigation.send_goal(target.x, target.y)
        self._progress = (math.inf, self.robot.clock.now())
        self.journal.write("goal", x=target.x, y=target.y, kind=target.kind,
                           t=self.robot.clock.now())

    def _send(self, target: Target, cause: str) -> None:
        self._enter(State.READY_TO_MOVE, cause)
        self._go(target)

    def _checkpoint(self, xy) -> None:
        xy = (float(xy[0]), float(xy[1]))
        if not self.checkpoints or (math.dist(self.checkpoints[-1], xy) >=
                                    self.control.checkpoint_spacing_m):
            self.checkpoints.append(xy)

    # --- scanning -------------------------------------------------------------------------
    def _begin_scan(self, now: float, phase: str) -> None:
        x, y = self._here()
        source = {}
        if now - self._cloud_t > self.control.scan_pose_max_age_s:
            # No recent cloud (lost, or thinned away while standing): the last one may be far
            # back on the way, the localisation knows where the robot stands.
            pose = self.robot.localisation.pose()
            x, y, source = float(pose[0]), float(pose[1]), {"pose_from": "localisation"}
        z = self.phase.floor_z + self.config.tls.height_m
        extra = self.robot.scanner.start_scan((x, y, z)) or {}
        self._operator_a = False
        self._scan_started = now
        self.scans += 1
        self.scan_phase = phase
        # clouds: how many the models were built from, so a replay can interleave them
        self.journal.write("scan", index=self.scans, phase=phase, x=x, y=y, z=z,
                           gain=self.target.gain if self.target else 0, t=now,
                           clouds=self.phase.clouds, **source, **extra)
        stats = self.phase.add_scan((x, y, z), prior=phase == "PK")
        if stats:
            self.journal.write("static_update", t=now, **stats)
        self.target = None
        self.next_target = self._plan_next(now)  # while the scan runs (§3.5.1)

    def _plan_next(self, now: float) -> Target | None:
        """The next target, or None with self.over set."""
        if self.scans >= self.max_sps:
            self.over = f"reached {self.max_sps} scanning positions"
            return None
        if now >= self.time_budget_s:
            self.over = f"time budget of {self.time_budget_s:.0f} s spent"
            return None
        here = self._here()
        # The PK SPs in order (one where the robot stands is done); with the parts processed
        # one after another, a later part's SPs wait for this part's NBS (§3.4.7).
        while self.pk and self.phase.pk_due(self.pk[0]):
            x, y = self.pk.pop(0)
            if math.dist((x, y), here) > self.control.start_tolerance_m:
                return Target(x, y, "pk")
        return self._decide(now)

    def _decide(self, now: float) -> Target | None:
        stats = self.phase.finish_prior()  # the batch after the PK SPs (§3.4.3)
        if stats:
            self.journal.write("static_update", t=now, **stats)
        d = self.phase.next_scan()
        self._journal_parts(now)  # a part's share, or its end and the next one's start
        self.journal.write("decision", action=d.action, reason=d.reason, gain=d.gain,
                           candidates=len(d.candidates), compute_s=d.compute_s, t=now,
                           clouds=self.phase.clouds,
                           **({"x": d.target[0], "y": d.target[1]} if d.target else {}))
        if d.action == "next_part":  # this part is done: the next one's PK SPs, then NBS
            return self._plan_next(now)
        if d.action == "scan":
            return Target(*d.target, "nbs", d.gain)
        if d.action == "return":
            return Target(*self.phase.start_xy, "return")
        self.over = d.reason
        return None

    def _journal_parts(self, now: float) -> None:
        for e in self.phase.take_part_events():
            self.journal.write("part", t=now, **e)

    def _scanning(self, now: float) -> None:
        cause = "scan finished"
        if not (self.robot.scanner.scan_finished() or self._operator_a):
            timeout = self.control.scan_timeout_s
            if timeout is None or now < self._scan_started + timeout:
                return
            # Neither the scanner nor the operator said it is done: give the scan up.
            action = self.control.on_scan_timeout
            self.journal.write("scan_timeout", index=self.scans, waited_s=now - self._scan_started,
                               action=action, t=now)
            cause = f"scan timeout: no end and no A after {timeout:.0f} s"
            if action == "end" and self.over is None:
                self.over = f"scan {self.scans} did not finish within {timeout:.0f} s"
                self.next_target = None
        if self.over is None and now >= self.time_budget_s:
            self.over, self.next_target = f"time budget of {self.time_budget_s:.0f} s spent", None
        target, self.next_target = self.next_target, None
        self._go_on(target, cause)

    def _go_on(self, target: Target | None, cause: str) -> None:
        """To the next target, or, when there is none (self.over says why), home."""
        if target is None:
            self._enter(State.END_OF_EXPERIMENT, f"{cause}; {self.over}")
        else:
            self._send(target, cause)

    # --- moving ---------------------------------------------------------------------------
    def _over_budget(self, now: float) -> bool:
        if now < self.time_budget_s:
            return False
        self.robot.navigation.cancel()
        self.over = f"time budget of {self.time_budget_s:.0f} s spent"
        self._enter(State.END_OF_EXPERIMENT, self.over)
        return True

    def _ready_to_move(self, now: float) -> None:
        status = self.robot.navigation.status()
        if self._over_budget(now):
            return
        if status in (NavStatus.ACCEPTED, NavStatus.REACHED):
            self._enter(State.MOVING, "target confirmed")
        elif status in (NavStatus.REJECTED, NavStatus.FAILED):
            self._lost_target()
            self._enter(State.STUCK, "goal rejected")
        elif now >= self._deadline:
            self._timed_out(now)

    def _moving(self, now: float) -> None:
        status = self.robot.navigation.status()
        if self._over_budget(now):
            return
        if status is NavStatus.REACHED:
            if self.target.kind == "return":  # back at the start: decide again from there
                self._go_on(self._decide(now), "at the start")
                return
            self._enter(State.SCANNING, "target reached", phase=self._phase_of(self.target))
        elif status in (NavStatus.FAILED, NavStatus.REJECTED, NavStatus.IDLE):
            self._lost_target()
            self._enter(State.STUCK, "robot stuck reported")
        elif why := self._no_progress(now):
            self._lost_target()
            self._enter(State.STUCK, why)
        elif now >= self._deadline:
            self._timed_out(now)

    def _no_progress(self, now: float) -> str | None:
        """Why the navigation's feedback says it is stuck, or None (§3.5.1 "robot stuck";
        a stack that keeps trying without moving closer never reports it itself)."""
        progress = self.robot.navigation.progress()
        if progress.recoveries > self.control.max_recoveries:
            return f"{progress.recoveries} recoveries"
        best, since = self._progress
        remaining = progress.distance_remaining_m
        if not math.isfinite(remaining):  # no feedback is no news, not "no progress"
            self._progress = (best, now)
        elif remaining < best - self.control.progress_min_m:
            self._progress = (remaining, now)
        elif now - since >= self.control.progress_timeout_s:
            return f"no progress for {self.control.progress_timeout_s:.0f} s"
        return None

    def _phase_of(self, target: Target | None) -> str:
        if target is not None and target.kind in ("pk", "nbs"):
            return target.kind.upper()
        return "PK" if self.pk else "NBS"

    def _timed_out(self, now: float) -> None:
        """Reach timeout: scan where the robot stands (Fig. 3.8), or skip the SP."""
        target = self.target
        self.robot.navigation.cancel()
        self.journal.write("unreachable", x=target.x, y=target.y, kind=target.kind,
                           reason="reach timeout", t=now)
        if self.control.on_reach_timeout == "skip" and target.kind in ("pk", "nbs"):
            self._lost_target()
            self._go_on(self._plan_next(now), "reach timeout, SP skipped")
            return
        self._enter(State.SCANNING, "reach timeout: scan where it stands",
                    phase=self._phase_of(target))

    def _lost_target(self) -> None:
        """An SP the robot could not reach: the NBS phase avoids it from now on."""
        if self.target is not None and self.target.kind == "nbs":
            self.phase.reject(self.target.xy)
            self.journal.write("rejected", x=self.target.x, y=self.target.y,
                               t=self.robot.clock.now())

    # --- recovery -------------------------------------------------------------------------
    def _stuck(self, now: float) -> None:
        status = self.robot.navigation.status()
        if status is NavStatus.IDLE or now >= self._entered + self.control.stop_timeout_s:
            self._enter(State.STOPPED, "stop confirmed")

    def _choose_checkpoint(self) -> None:
        """The first safe checkpoint, newest first: far enough away, footprint known free."""
        here = self._here()
        far = [xy for xy in reversed(self.checkpoints) if xy not in self._tried and
               math.dist(xy, here) >= self.control.checkpoint_min_distance_m]
        safe = [xy for xy, ok in zip(far, self.phase.footprint_free(far)) if ok] if far else []
        if not safe:
            self.target = None
            return
        xy = safe[0]
        self._tried.add(xy)
        self.journal.write("checkpoint", x=xy[0], y=xy[1], t=self.robot.clock.now())
        self._go(Target(*xy, "checkpoint"))

    def _stopped(self, now: float) -> None:
        if self.target is None:
            self._enter(State.SCANNING, "no safe checkpoint: scan where it stands")
            return
        status = self.robot.navigation.status()
        if status in (NavStatus.ACCEPTED, NavStatus.REACHED):
            self._enter(State.GOING_BACK, "safe target confirmed")
        elif status in (NavStatus.REJECTED, NavStatus.FAILED):
            self._choose_checkpoint()  # the next one
        elif now >= self._deadline:
            self._enter(State.SCANNING, "no checkpoint confirmed: scan where it stands")

    def _going_back(self, now: float) -> None:
        status = self.robot.navigation.status()
        if self._over_budget(now):
            return
        if status is NavStatus.REACHED:
            self._tried.clear()
            self._enter(State.SCANNING, "safe target reached")
        elif status in (NavStatus.FAILED, NavStatus.REJECTED, NavStatus.IDLE):
            self._enter(State.STUCK, "robot stuck reported on the way back")
        elif why := self._no_progress(now):
            self._enter(State.STUCK, why + " on the way back")
        elif now >= self._deadline:
            self.robot.navigation.cancel()
            self._tried.clear()
            self._enter(State.SCANNING, "safe target timeout: scan where it stands")

    # --- the end ----------------------------------------------------------------------------
    def _end_of_experiment(self, now: float) -> None:
        status = self.robot.navigation.status()
        if status is NavStatus.REACHED:
            self._idle_at_end(now, "at the start")
        elif status in (NavStatus.FAILED, NavStatus.REJECTED):
            self._idle_at_end(now, "the start could not be reached")
        elif now >= self._deadline:
            self.robot.navigation.cancel()
            self._idle_at_end(now, "the start was not reached in time")

    def _idle_at_end(self, now: float, cause: str) -> None:
        self.target = None
        self._enter(State.IDLE, cause + ("; paused" if self.paused else ""))
        if not self.paused:
            self.journal.write("stop", reason=self.over, scans=self.scans, t=now,
                               clouds=self.phase.clouds,
                               dropped_points=self.phase.dropped_points,
                               erased_voxels=self.phase.erased_voxels)

    def _idle(self, now: float) -> None:
        pass

    def _teleop(self, now: float) -> None:
        pass  # the operator's commands drive it (_operator)

    # --- the operator (§3.5.2) ------------------------------------------------------------
    def _operator(self, now: float) -> None:
        try:
            command = self.teleop.update(self.robot.operator.joy())
        except JoyError as err:  # a wrong pad layout must not stop the mission
            if str(err) != self._joy_error:
                self.journal.write("joy_error", message=str(err), t=now)
                self._joy_error = str(err)
            return
        nav = self.robot.navigation
        if (command.manual or self._held) and self.state is not State.TELEOP:
            nav.cancel()
            self._interrupted = self.state
            self._teleop_since = now
            self._enter(State.TELEOP, "LT held: stop" if command.stop_held else
                        "bumper held: manual drive" if command.manual else
                        "pause requested: stop")
        if self.state is State.TELEOP:
            nav.drive(*(command.drive or (0.0, 0.0)))
            if not (command.manual or self._held):
                nav.drive(0.0, 0.0)
                self._resume_after_teleop(now)
        self._buttons(now, command)

    def _resume_after_teleop(self, now: float) -> None:
        back = self._interrupted or State.IDLE
        self._deadline += now - self._teleop_since  # teleop time is not the goal's
        deadline = self._deadline
        self._interrupted = None
        self.journal.write("state", t=now, **{"from": State.TELEOP.value}, to=back.value,
                           cause="teleop released: autonomy again")
        self.state, self._entered = back, now
        if back in (State.READY_TO_MOVE, State.MOVING, State.GOING_BACK,
                    State.END_OF_EXPERIMENT, State.STOPPED) and self.target is not None:
            self.robot.navigation.send_goal(self.target.x, self.target.y)  # it was cancelled
            self._deadline = deadline
            self._progress = (math.inf, now)  # standing in teleop was no lack of progress
        elif back is State.STUCK:
            self.robot.navigation.cancel()

    def _buttons(self, now: float, command: TeleopCommand) -> None:
        for button in sorted(command.pressed):
            self.journal.write("button", button=button.upper(), state=self.state.value, t=now)
            if button == "a":
                self._operator_a = True  # scan finished (there is no link to the TLS)
            elif button == "start":
                self.robot.navigation.clear_local_map()
            elif self.state is State.TELEOP:
                continue  # B, X and Y act on autonomy; the operator has the robot now
            elif button == "b" and self.state is State.IDLE:
                self._resume(now)
            elif button == "x" and self.state not in (State.IDLE, State.END_OF_EXPERIMENT):
                self._home_and_pause("operator: X (home and pause)")
            elif button == "y" and self.state in (State.READY_TO_MOVE, State.MOVING,
                                                  State.STUCK, State.STOPPED,
                                                  State.GOING_BACK):
                self.robot.navigation.cancel()
                phase = self._phase_of(self.target)
                self.target = Target(*self._here(), "operator")
                self._enter(State.SCANNING, "operator: Y (scan here)", phase=phase)

    def _home_and_pause(self, cause: str) -> None:
        self.robot.navigation.cancel()
        if self.state is State.SCANNING:
            pass  # the planned next SP waits for the resume
        elif self.target is not None and self.target.kind in ("pk", "nbs", "return"):
            self.next_target = self.target
        self.paused = True
        self._enter(State.END_OF_EXPERIMENT, cause)

    # --- the node's services (the same as the buttons, for a remote operator) ------------
    def pause(self) -> str:
        """Stop where it stands and hold, as LT held does, until resume()."""
        self._held = True
        self.journal.write("service", name="pause", state=self.state.value,
                           t=self.robot.clock.now())
        return "holding" if self.state is not State.IDLE else "idle"

    def resume(self) -> str:
        """Release a pause(); in IDLE after X or go_home(), start again (as B does)."""
        now = self.robot.clock.now()
        self.journal.write("service", name="resume", state=self.state.value, t=now)
        if self._held:
            self._held = False  # the next step() leaves TELEOP
            return "released"
        if self.state is State.IDLE:
            paused = self.paused
            self._resume(now)
            return "resumed" if paused else "the experiment is over"
        return f"nothing to resume in {self.state.value}"

    def go_home(self) -> str:
        """Go to the start and pause there, as X does."""
        self.journal.write("service", name="go_home", state=self.state.value,
                           t=self.robot.clock.now())
        if self.state in (State.IDLE, State.END_OF_EXPERIMENT, State.TELEOP):
            return f"not in {self.state.value}"
        self._home_and_pause("service: go home and pause")
        return "going home"

    def _resume(self, now: float) -> None:
        if not self.paused:
            self.journal.write("resume_refused", reason=f"the experiment is over: {self.over}",
                               t=now)
            return
        self.paused = False
        if self.next_target is not None:
            target, self.next_target = self.next_target, None
            self._send(target, "operator: B (resume)")
        else:
            self._enter(State.SCANNING, "operator: B (resume): started again")

