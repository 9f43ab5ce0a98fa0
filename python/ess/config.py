"""Typed configuration: the defaults in config/*.yaml, then the user's file, then command-line
overrides. Every value is checked; a bad one is named with the file that set it."""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import functools
import itertools
import math
import operator
import re
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Literal

import yaml

from ess.errors import InputError
from ess.fileio import atomic_path
from ess.resources import config_path


def _rule(**limits: float) -> Any:
    """A required dataclass field with numeric limits (gt, ge, le) checked at load time."""
    return field(metadata=limits)


@dataclass(frozen=True)
class ScannerConfig:
    name: str
    h_fov_deg: float = _rule(gt=0, le=360)
    v_min_deg: float = _rule(ge=-90, le=90)  # elevation from the horizon of the lowest ray
    v_max_deg: float = _rule(ge=-90, le=90)  # ... and of the highest (+90 = zenith)
    h_step_deg: float = _rule(gt=0, le=90)
    v_step_deg: float = _rule(gt=0, le=90)
    min_range_m: float = _rule(ge=0)
    max_range_m: float = _rule(gt=0)
    range_noise_m: float = _rule(ge=0)  # σ of range at min_range_m ...
    range_noise_far_m: float = _rule(ge=0)  # ... and at max_range_m (linear in between)
    scan_duration_s: float = _rule(gt=0)
    height_m: float = _rule(ge=0)  # sensor above the floor

    @property
    def angular_step_deg(self) -> float:
        """The one angular step of a scanner with equal steps (the TLS)."""
        if self.h_step_deg != self.v_step_deg:
            raise ValueError(f"{self.name}: steps differ ({self.h_step_deg}° × "
                             f"{self.v_step_deg}°); use h_step_deg and v_step_deg")
        return self.h_step_deg

    @property
    def polar_range_deg(self) -> tuple[float, float]:
        """(φ_min, φ_max) from the zenith, the φ of Eqs. 3.3–3.5."""
        return 90.0 - self.v_max_deg, 90.0 - self.v_min_deg

    def range_noise_at(self, r: float) -> float:
        t = min(max((r - self.min_range_m) / (self.max_range_m - self.min_range_m), 0.0), 1.0)
        return self.range_noise_m + t * (self.range_noise_far_m - self.range_noise_m)


@dataclass(frozen=True)
class RobotConfig:
    length_m: float = _rule(gt=0)
    width_m: float = _rule(gt=0)
    safety_margin_m: float = _rule(ge=0)
    inflation_radius_m: float | None = _rule(ge=0)  # None: derived, see inflation_m
    speed_m_s: float = _rule(gt=0)
    accel_m_s2: float = _rule(gt=0)
    pose_noise_xy_m: float = _rule(ge=0)  # simulated localisation error (σ, per pose)
    pose_noise_yaw_deg: float = _rule(ge=0)
    stuck_timeout_s: float = _rule(gt=0)  # navigation: no progress this long = stuck

    @property
    def inflation_m(self) -> float:
        """Obstacle inflation: the circumscribed circle (turning on the spot) + margin."""
        if self.inflation_radius_m is not None:
            return self.inflation_radius_m
        return math.hypot(self.length_m / 2, self.width_m / 2) + self.safety_margin_m


@dataclass(frozen=True)
class PlannerConfig:
    z_band: tuple[float, float]  # above the floor: projected to the 2D grid (§3.3.1)
    target_band: tuple[float, float]  # above the floor: 3D voxels that count for coverage
    floor_z: float | None  # None: detect the floor level
    candidate_step_m: float = _rule(gt=0)
    candidate_offset_m: float = _rule(ge=0)
    max_redraws: int = _rule(ge=0)
    dims: Literal[2, 3]
    visibility: Literal["auto", "2d", "tls", "forward"]
    circle: Literal["angle", "bresenham"]
    angle_step_2d_deg: float = _rule(gt=0, le=45)
    angle_step_3d_deg: float = _rule(gt=0, le=45)
    traversal: Literal["dense", "castray"]
    sps: int = _rule(ge=1)
    min_gain: int = _rule(ge=0)
    first: Literal["start", "best"]
    parts: int = _rule(ge=1)
    part_mode: Literal["merged", "sequential"]
    order: Literal["improved", "greedy"]  # SP visiting order driven (§3.3.5)
    seed: int = _rule(ge=0)

    @property
    def visibility_mode(self) -> str:
        """'auto' resolved: 2D visited cells, or the TLS reverse visibility in 3D."""
        if self.visibility != "auto":
            return self.visibility
        return "2d" if self.dims == 2 else "tls"


@dataclass(frozen=True)
class NbsConfig:
    """The Next-Best-Scan phase (§3.4); see config/nbs.yaml for every value's reason."""

    neighbourhood_m: float = _rule(gt=0)  # side of the square of candidates around the robot
    candidates: int = _rule(ge=1)  # about this many SPCs: the lattice step follows the side
    min_candidates: int = _rule(ge=1)  # fewer: grow the neighbourhood and sample again
    growth: float = _rule(gt=1)
    max_growths: int = _rule(ge=0)
    noise_sigma_m: float = _rule(ge=0)  # the N(0, 1) disturbance of each sample
    min_distance_m: float = _rule(ge=0)  # from the current position
    max_redraws: int = _rule(ge=0)
    gain_step_deg: float = _rule(gt=0, le=10)  # Eq. 3.6
    gain_band: tuple[float, float]  # height above the floor where unknown voxels count
    gain_threshold: int = _rule(ge=0)  # below: return to the start (§3.4.6)
    after_return: Literal["stop", "continue"]
    max_sps: int = _rule(ge=1)  # all SPs of the mission, PK ones included
    time_budget_s: float = _rule(gt=0)
    operator_filter: bool
    operator_sector_deg: float = _rule(ge=0, le=360)
    operator_distance_m: float = _rule(ge=0)
    eraser_every: int = _rule(ge=0)  # every n-th cloud; 0 = never
    lidar_spacing_m: float = _rule(gt=0)


@dataclass(frozen=True)
class ControlConfig:
    """The high-level controller (§3.5.1); see config/control.yaml for the reasons."""

    reach_timeout_s: float = _rule(gt=0)  # a goal is given up after this ...
    reach_timeout_per_m_s: float = _rule(ge=0)  # ... plus this per metre of straight line
    on_reach_timeout: Literal["scan", "skip"]
    stop_timeout_s: float = _rule(gt=0)
    checkpoint_spacing_m: float = _rule(gt=0)
    checkpoints_kept: int = _rule(ge=1)
    checkpoint_min_distance_m: float = _rule(ge=0)
    start_tolerance_m: float = _rule(ge=0)
    progress_timeout_s: float = _rule(gt=0)
    progress_min_m: float = _rule(ge=0)
    max_recoveries: int = _rule(ge=0)
    scan_timeout_s: float | None = _rule(gt=0)  # a scan not finished by then is given up
    on_scan_timeout: Literal["continue", "end"]  # ... and the mission goes on, or ends
    scan_pose_max_age_s: float = _rule(ge=0)  # an older last cloud: scan at the localisation


@dataclass(frozen=True)
class TeleopConfig:
    """Game-pad indices into sensor_msgs/Joy arrays and teleop limits (§3.5.2)."""

    button_a: int = _rule(ge=0)
    button_b: int = _rule(ge=0)
    button_x: int = _rule(ge=0)
    button_y: int = _rule(ge=0)
    button_lb: int = _rule(ge=0)
    button_rb: int = _rule(ge=0)
    button_start: int = _rule(ge=0)
    axis_lt: int = _rule(ge=0)
    axis_rt: int = _rule(ge=0)
    axis_linear: int = _rule(ge=0)
    axis_angular: int = _rule(ge=0)
    trigger_held_below: float = _rule(ge=-1, le=1)
    stick_deadzone: float = _rule(ge=0, le=1)
    max_linear_m_s: float = _rule(gt=0)
    max_angular_deg_s: float = _rule(gt=0)


@dataclass(frozen=True)
class RosConfig:
    """Topics, frames and QoS of the ROS 2 node (config/ros.yaml has every value's reason)."""

    map_frame: str
    lidar_topic: str
    lidar_reliability: Literal["best_effort", "reliable"]
    lidar_depth: int = _rule(ge=1)
    lidar_offset_x_m: float
    lidar_offset_y_m: float
    lidar_offset_z_m: float | None
    lidar_offset_yaw_deg: float
    lidar_min_range_m: float = _rule(ge=0)
    cloud_min_travel_m: float = _rule(ge=0)
    cloud_min_turn_deg: float = _rule(ge=0)
    pose_topic: str
    pose_type: Literal["pose_with_covariance", "odometry"]
    pose_gap_s: float = _rule(gt=0)
    pending_clouds: int = _rule(ge=1)
    joy_topic: str
    cmd_vel_topic: str
    navigate_action: str
    clear_costmap_service: str
    goal_response_timeout_s: float = _rule(gt=0)
    scan_done_service: str
    scan_time_s: float | None = _rule(gt=0)
    state_topic: str
    events_topic: str
    markers_topic: str
    path_topic: str
    grid_topic: str
    dynamic_model_topic: str
    static_model_topic: str
    model_period_s: float = _rule(gt=0)
    service_prefix: str
    step_rate_hz: float = _rule(gt=0)
    clock_rate_hz: float = _rule(gt=0)


@dataclass(frozen=True)
class MissionConfig:
    """What plays the mission (config/mission.yaml has the reasons)."""

    planner: Literal["ess", "frontier"]  # ESS (PK + NBS static scans) or the §4.1 baseline
    mode: Literal["robot", "point"]  # the Husky in the hall, or §4.2's point robot


@dataclass(frozen=True)
class OutputConfig:
    """How a mission folder stores its gathered clouds (config/output.yaml has the reasons)."""

    format: Literal["laz", "ply"]  # tls/lidar/gathered.laz (compressed) or the plain PLY
    tls_voxel_m: float = _rule(ge=0)  # each TLS scan thinned to its first point per voxel;
    #   0: every point


@dataclass(frozen=True)
class EvaluationConfig:
    """Scoring gathered data (§3.6.2); config/evaluation.yaml has every value's reason."""

    thresholds_m: tuple[float, float, float, float]
    borders_m: tuple[float, float, float]
    density_within_m: tuple[float, float, float]
    density_max_m: float = _rule(gt=0)
    heatmap_cell_m: float = _rule(gt=0)
    crop_margin_m: float = _rule(ge=0)
    icp_schedule_m: tuple[float, float, float]
    icp_max_iterations: int = _rule(ge=1)
    source_voxel_m: float = _rule(gt=0)
    max_target_points: int = _rule(ge=100)
    min_points: int = _rule(ge=1)
    inlier_m: float = _rule(gt=0)
    min_observed: float = _rule(ge=0, le=1)


@dataclass(frozen=True)
class FrontierConfig:
    """The §4.1 frontier-exploration baseline (config/frontier.yaml has the reasons)."""

    min_cluster_cells: int = _rule(ge=1)  # smaller frontier clusters are noise, not goals
    cost_offset_m: float = _rule(ge=0)  # added to every path length: a goal's fixed cost
    goal_tolerance_m: float = _rule(ge=0)  # frontier cells this near a dead goal are skipped
    min_progress_cells: int = _rule(ge=0)  # a goal reached with fewer new known cells: dead
    max_failures: int = _rule(ge=1)  # goals failed in a row before the mission stops
    gathered_voxel_m: float = _rule(gt=0)  # gathered.laz: one point per voxel of this edge
    volumetric: bool  # 3D frontiers once the 2D ones are done, until the budget is spent
    min_cluster_voxels: int = _rule(ge=1)  # smaller 3D frontier clusters are noise
    view_band_m: float = _rule(gt=0)  # viewpoints up to this far beyond the least distance


@dataclass(frozen=True)
class NavAbortFault:
    """The navigation aborts a goal on the way (Nav2: the controller or planner gives up)."""

    probability: float = _rule(ge=0, le=1)  # per goal sent
    goals: tuple[int, ...] = _rule(ge=1)  # and these goals (1 = the first one sent)


@dataclass(frozen=True)
class StuckFault:
    """The robot stops moving on the way (a cable, a pallet edge) while the stack tries on."""

    probability: float = _rule(ge=0, le=1)  # per goal sent
    goals: tuple[int, ...] = _rule(ge=1)  # and these goals
    for_s: float = _rule(gt=0)  # how long it cannot move
    reported: bool  # the navigation says so after robot.stuck_timeout_s (Nav2's checker)


@dataclass(frozen=True)
class BlockedGoalFault:
    """An object that is not in the twin (a pallet, a parked forklift) stands on the goal."""

    probability: float = _rule(ge=0, le=1)  # per goal sent
    goals: tuple[int, ...] = _rule(ge=1)  # and these goals
    radius_m: float = _rule(gt=0)  # a vertical cylinder this wide ...
    height_m: float = _rule(gt=0)  # ... and this tall


@dataclass(frozen=True)
class ScanHangFault:
    """The TLS never reports the end of a scan and the operator never presses A."""

    probability: float = _rule(ge=0, le=1)  # per scan
    scans: tuple[int, ...] = _rule(ge=1)  # and these scans (1 = the first)


@dataclass(frozen=True)
class LidarDropoutFault:
    """LiDAR clouds that never arrive (a driver or network hiccup)."""

    probability: float = _rule(ge=0, le=1)  # per cloud
    at_s: tuple[float, ...] = _rule(ge=0)  # and none from each of these times ...
    for_s: float = _rule(gt=0)  # ... for this long


@dataclass(frozen=True)
class BadPointsFault:
    """Clouds with NaN/Inf points (the driver's no-return pixels, a corrupted packet)."""

    probability: float = _rule(ge=0, le=1)  # per cloud
    fraction: float = _rule(gt=0, le=10)  # extra non-finite points, as a share of its points


@dataclass(frozen=True)
class LocalisationFault:
    """The believed pose drifts and jumps (x, y, z, yaw); the maps are built from it."""

    drift_xy_m_per_min: float = _rule(ge=0)  # in a direction drawn once
    drift_z_m_per_min: float  # signed
    drift_yaw_deg_per_min: float  # signed
    max_drift_xy_m: float = _rule(ge=0)  # the drift grows up to these and stays there
    max_drift_z_m: float = _rule(ge=0)
    max_drift_yaw_deg: float = _rule(ge=0)
    jump_at_s: tuple[float, ...] = _rule(ge=0)  # sudden jumps at these times, each by:
    jump_xy_m: float = _rule(ge=0)  # this far in a direction drawn per jump
    jump_z_m: float  # signed
    jump_yaw_deg: float  # signed


@dataclass(frozen=True)
class TeleopFault:
    """The operator takes the game pad at random times: LT (stop) or a bumper (drive)."""

    per_hour: float = _rule(ge=0)  # interventions per hour of mission (Poisson)
    at_s: tuple[float, ...] = _rule(ge=0)  # and at these times
    for_s: float = _rule(gt=0)  # each one this long
    drive_share: float = _rule(ge=0, le=1)  # the share that drives (bumper + stick)


@dataclass(frozen=True)
class FaultsConfig:
    """Faults the simulator injects (ess.sim.faults); config/faults.yaml has the reasons."""

    nav_abort: NavAbortFault
    stuck: StuckFault
    blocked_goal: BlockedGoalFault
    scan_hang: ScanHangFault
    lidar_dropout: LidarDropoutFault
    bad_points: BadPointsFault
    localisation: LocalisationFault
    teleop: TeleopFault

    @property
    def enabled(self) -> bool:
        """Whether any fault can happen (else the simulator runs exactly as without them)."""
        f, loc = self, self.localisation
        return bool(
            f.nav_abort.probability or f.nav_abort.goals or f.stuck.probability or f.stuck.goals
            or f.blocked_goal.probability or f.blocked_goal.goals or f.scan_hang.probability
            or f.scan_hang.scans or f.lidar_dropout.probability or f.lidar_dropout.at_s
            or f.bad_points.probability or f.teleop.per_hour or f.teleop.at_s
            or (loc.drift_xy_m_per_min and loc.max_drift_xy_m)
            or (loc.drift_z_m_per_min and loc.max_drift_z_m)
            or (loc.drift_yaw_deg_per_min and loc.max_drift_yaw_deg)
            or (loc.jump_at_s and (loc.jump_xy_m or loc.jump_z_m or loc.jump_yaw_deg)))


@dataclass(frozen=True)
class PeopleConfig:
    """Moving people in the simulated hall (ess.sim.people); config/people.yaml has reasons."""

    operator: bool  # an operator follows the robot (the reason for the 60° / 2 m filter)
    operator_distance_m: float = _rule(gt=0)  # this far behind it, along its path
    walkers: int = _rule(ge=0)  # people walking to and fro on routes across the hall
    walker_speed_m_s: float = _rule(gt=0)
    min_route_m: float = _rule(gt=0)  # a walker's route is at least this long
    radius_m: float = _rule(gt=0)  # a person: a vertical cylinder this wide ...
    height_m: float = _rule(gt=0)  # ... and this tall

    @property
    def enabled(self) -> bool:
        return self.operator or self.walkers > 0


@dataclass(frozen=True)
class Config:
    planner: PlannerConfig
    robot: RobotConfig
    tls: ScannerConfig
    lidar: ScannerConfig
    nbs: NbsConfig
    control: ControlConfig
    teleop: TeleopConfig
    ros: RosConfig
    mission: MissionConfig
    output: OutputConfig
    evaluation: EvaluationConfig
    frontier: FrontierConfig
    faults: FaultsConfig
    people: PeopleConfig


SECTIONS = {"planner": PlannerConfig, "robot": RobotConfig, "nbs": NbsConfig, "tls": ScannerConfig,
            "lidar": ScannerConfig, "control": ControlConfig, "teleop": TeleopConfig,
            "ros": RosConfig, "mission": MissionConfig, "output": OutputConfig,
            "evaluation": EvaluationConfig, "frontier": FrontierConfig, "faults": FaultsConfig,
            "people": PeopleConfig}
_ORDERED = {ScannerConfig: [("min_range_m", "max_range_m"), ("v_min_deg", "v_max_deg")]}
_LIMITS = {"gt": (operator.gt, ">"), "ge": (operator.ge, ">="), "le": (operator.le, "<=")}
_CLI = "command line"
_ROS_NAME = re.compile(r"/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*")
_ROS_NAMED = ("_topic", "_service", "_action", "_prefix", "_frame")


def _keys(section: str) -> list[str]:
    names = [f.name for f in fields(SECTIONS[section])]  # scanners add two shorthands
    return names + ["preset", "angular_step_deg"] if section in ("tls", "lidar") else names


@functools.cache
def _hints(cls: type) -> dict:
    """The field types of a config dataclass. The annotations are strings (postponed
    evaluation), so resolving them costs far more than the rest of loading a config."""
    return typing.get_type_hints(cls)


def _group(section: str, key: str) -> Any:
    """The dataclass of the nested group `key` of `section` (faults.stuck), or None."""
    cls = SECTIONS[section]
    if key not in {f.name for f in fields(cls)}:
        return None
    tp = _hints(cls)[key]
    return tp if dataclasses.is_dataclass(tp) else None


class _Bad(Exception):
    """A value that does not fit its field; the argument says what was expected."""


def _number(v: Any) -> bool:
    try:  # an int beyond every float (OverflowError) is no number of a config either
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    except OverflowError:
        return False


def _convert(v: Any, tp: Any, meta: Mapping) -> Any:
    """`v` checked against the field type `tp` and limits `meta`, as the dataclass holds it."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is Literal:  # the type too: dims 2.0 is not the integer 2
        if any(type(v) is type(a) and v == a for a in args):
            return v
        raise _Bad("one of " + ", ".join(repr(a) for a in args))
    if origin is types.UnionType:  # X | None
        try:
            return None if v is None else _convert(v, args[0], meta)
        except _Bad as bad:
            raise _Bad(f"{bad} or null") from None
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:  # a list of any length
        try:
            _convert(None, args[0], meta)
        except _Bad as bad:
            each = f"a list (each {bad})"
        if not isinstance(v, (list, tuple)):
            raise _Bad(each)
        try:
            return tuple(sorted(_convert(x, args[0], meta) for x in v))
        except _Bad:
            raise _Bad(each) from None
    if origin is tuple:
        if (isinstance(v, (list, tuple)) and len(v) == len(args) and all(map(_number, v))
                and all(a < b for a, b in zip(v, v[1:]))):
            return tuple(float(x) for x in v)
        raise _Bad(f"a list of {len(args)} increasing numbers")
    if tp is str:
        if isinstance(v, str) and v:
            return v
        raise _Bad("a non-empty string")
    if tp is bool:
        if isinstance(v, bool):
            return v
        raise _Bad("true or false")
    if (_number(v) and (tp is float or isinstance(v, int))
            and all(test(v, meta[k]) for k, (test, _) in _LIMITS.items() if k in meta)):
        return float(v) if tp is float else v
    limits = " and ".join(f"{op} {meta[k]:g}" for k, (_, op) in _LIMITS.items() if k in meta)
    raise _Bad(f"{'an integer' if tp is int else 'a number'} {limits}".strip())


def _build(section: str, values: dict, sources: dict) -> Any:
    """The section's dataclass; `sources` maps each key to (file, order in which it was set)."""
    return _build_class(SECTIONS[section], section, values, sources)


def _build_class(cls: Any, section: str, values: dict, sources: dict) -> Any:
    """`cls` from `values`; a field that is itself a dataclass (a group, faults.stuck) is
    built from the keys 'group.key'. `section` is the dotted name for messages."""
    hints, kw = _hints(cls), {}
    for f in fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            pre = f.name + "."
            kw[f.name] = _build_class(hints[f.name], section + "." + f.name,
                                      {k[len(pre):]: v for k, v in values.items()
                                       if k.startswith(pre)},
                                      {k[len(pre):]: v for k, v in sources.items()
                                       if k.startswith(pre)})
            continue
        if f.name not in values:
            raise InputError("missing key (the bundled defaults are incomplete)",
                             path=config_path(), field=f"{section}.{f.name}")
        try:
            kw[f.name] = _convert(values[f.name], hints[f.name], f.metadata)
        except _Bad as bad:
            raise InputError(f"expected {bad}, got {values[f.name]!r}",
                             path=sources[f.name][0], field=f"{section}.{f.name}") from None
    checks = [(f"{lo} < {hi}", kw[lo] < kw[hi], f"{kw[lo]:g} >= {kw[hi]:g}", (lo, hi))
              for lo, hi in _ORDERED.get(cls, [])]
    if cls is PlannerConfig:  # an explicit visibility must fit the dimension
        want = "'2d'" if kw["dims"] == 2 else "'tls' or 'forward'"
        checks.append((f"{want} (or 'auto') with dims {kw['dims']}", kw["visibility"] == "auto"
                       or (kw["dims"] == 2) == (kw["visibility"] == "2d"),
                       repr(kw["visibility"]), ("dims", "visibility")))
    if cls is RosConfig:  # a name rclpy would refuse only at start-up, named now
        checks += [("a ROS name (letters, digits, _ and /, not starting with a digit)",
                    bool(_ROS_NAME.fullmatch(kw[f.name])), repr(kw[f.name]), (f.name,))
                   for f in fields(cls) if f.name.endswith(_ROS_NAMED)]
    for expected, ok, got, keys in checks:
        if not ok:  # blame the key that was set last: that is the one the user just changed
            key = max(keys, key=lambda k: sources[k][1])
            raise InputError(f"expected {expected}, got {got}", path=sources[key][0],
                             field=f"{section}.{key}")
    return cls(**kw)


# The bundled defaults as parsed, per file and its (mtime, size): a study loads the
# configuration of each of its hundreds of runs, and parsing them is most of the time.
_DEFAULTS_READ: dict[Path, tuple[tuple[int, int], Any]] = {}


def _read_default(path: Path) -> Any:
    """A bundled default file (config_path()), parsed once while it does not change."""
    path = Path(path)
    try:
        st = path.stat()
    except OSError:
        return _read_yaml(path)  # _read_yaml names what is wrong
    stamp = (st.st_mtime_ns, st.st_size)
    cached = _DEFAULTS_READ.get(path)
    if cached is None or cached[0] != stamp:
        cached = _DEFAULTS_READ[path] = (stamp, _read_yaml(path))
    return copy.deepcopy(cached[1])  # the loader's layers may keep (and change) its parts


def _read_yaml(path: Path) -> Any:
    try:
        with open(path, encoding="utf-8") as fh:
            return yaml.safe_load(fh)
    except FileNotFoundError:
        raise InputError("no such config file", path=path) from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise InputError(f"not readable YAML: {' '.join(str(exc).split())}", path=path) from None


def _section_name(name: Any, source: Any, shown: Any = None) -> str:
    if name not in SECTIONS:
        raise InputError(f"unknown section; valid sections: {', '.join(SECTIONS)}",
                         path=source, field=str(name if shown is None else shown))
    return name


class _Layers:
    """Raw values per section and, per key, the file (or command line) that set it last."""

    def __init__(self, presets: dict, presets_path: Path):
        self.values: dict = {s: {} for s in SECTIONS}
        self.sources: dict = {s: {} for s in SECTIONS}
        self.presets, self.presets_path, self._order = presets, presets_path, itertools.count()

    def set(self, section: str, key: str, value: Any, source: Any) -> None:
        head, dot, sub = key.partition(".")
        group = _group(section, head)
        if group is not None:  # a nested group: {stuck: {for_s: 60}} or 'stuck.for_s'
            if not dot:
                if not isinstance(value, dict):
                    raise InputError("expected a mapping of keys", path=source,
                                     field=f"{section}.{key}")
                for k, v in value.items():
                    self.set(section, f"{head}.{k}", v, source)
                return
            names = [f.name for f in fields(group)]
            if sub not in names:
                raise InputError(f"unknown key; valid keys: {', '.join(names)}", path=source,
                                 field=f"{section}.{key}")
            self.values[section][key] = value
            self.sources[section][key] = (source, next(self._order))
            return
        if key not in _keys(section):
            raise InputError(f"unknown key; valid keys: {', '.join(_keys(section))}",
                             path=source, field=f"{section}.{key}")
        if key == "preset":
            self.preset(section, value, source)
        elif key == "angular_step_deg":  # shorthand for equal steps
            self.set(section, "h_step_deg", value, source)
            self.set(section, "v_step_deg", value, source)
        else:
            self.values[section][key] = value
            self.sources[section][key] = (source, next(self._order))

    def preset(self, section: str, name: Any, source: Any) -> None:
        if not isinstance(name, str) or name not in self.presets:
            raise InputError(f"unknown scanner preset {name!r}; valid presets: "
                             f"{', '.join(self.presets)}", path=source, field=section)
        for key, value in {"name": name, **self.presets[name]}.items():
            self.set(section, key, value, self.presets_path)

    def section(self, section: str, data: Any, source: Any) -> None:
        scanner = section in ("tls", "lidar")
        if scanner and isinstance(data, str):
            return self.preset(section, data, source)
        if not isinstance(data, dict):
            raise InputError("expected a mapping of keys" + " or a preset name" * scanner,
                             path=source, field=section)
        if "preset" in data:  # the preset first, the other keys refine it
            self.preset(section, data["preset"], source)
        for key, value in data.items():
            if key != "preset":
                self.set(section, str(key), value, source)


def load_config(path: str | Path | None = None, overrides: Mapping | None = None) -> Config:
    """Defaults, then the file at `path` (sections planner, robot, tls, lidar), then
    `overrides` ({'planner.sps': 20, 'tls': 'BLK360-0.03'}; None values are skipped, strings
    are read as YAML so '20' from a command line is the integer 20)."""
    scanners_path = config_path("scanners.yaml")
    scanners = _read_default(scanners_path)
    if not isinstance(scanners, dict) or not isinstance(scanners.get("presets"), dict):
        raise InputError("expected a mapping with 'presets', 'tls', 'lidar'", path=scanners_path)
    layers = _Layers(scanners["presets"], scanners_path)
    for section in ("planner", "robot", "nbs", "control", "teleop", "ros", "mission", "output",
                    "evaluation", "frontier", "faults", "people"):
        layers.section(section, _read_default(config_path(f"{section}.yaml")),
                       config_path(f"{section}.yaml"))
    for section in ("tls", "lidar"):
        layers.preset(section, scanners.get(section), scanners_path)
    if path is not None:
        data = _read_yaml(Path(path))
        if not isinstance(data, (dict, type(None))):
            raise InputError(f"expected a mapping with sections {', '.join(SECTIONS)}",
                             path=path)
        for section, value in (data or {}).items():
            layers.section(_section_name(section, path), value, Path(path))
    for dotted, value in (overrides or {}).items():
        section, _, key = str(dotted).partition(".")
        if value is None:
            continue
        if isinstance(value, str) and key not in ("name", "preset", ""):
            with contextlib.suppress(yaml.YAMLError):
                value = yaml.safe_load(value)
        if key:
            layers.set(_section_name(section, _CLI, dotted), key, value, _CLI)
        else:
            layers.section(_section_name(section, _CLI, dotted), value, _CLI)
    return Config(**{s: _build(s, layers.values[s], layers.sources[s]) for s in SECTIONS})


def scanner_presets() -> list[str]:
    """Names of the bundled scanner presets."""
    return list(_read_default(config_path("scanners.yaml"))["presets"])


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in fields(value)}
    return [_plain(v) for v in value] if isinstance(value, tuple) else value


def config_to_dict(config: Config) -> dict:
    """Plain YAML-able sections (tuples become lists, groups mappings); load_config reads it
    back."""
    return {s: _plain(getattr(config, s)) for s in SECTIONS}


def save_config(config: Config, path: str | Path) -> Path:
    """Write the config actually used (e.g. a mission folder's config.yaml) atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(yaml.safe_dump(config_to_dict(config), sort_keys=False), encoding="utf-8")
    return Path(path)
