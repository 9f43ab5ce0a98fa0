"""`ess simulate` as one call: the PK plan on the prior, then the mission in the truth."""

from __future__ import annotations

from pathlib import Path

from ess import checkpoint
from ess.config import Config
from ess.errors import InputError
from ess.planning.run_plan import run_plan
from ess.sim.frontier_mission import run_frontier_mission
from ess.sim.ground_truth import GroundTruth
from ess.sim.mission import SimMission, run_mission, run_to_end
from ess.sim.operator_script import load_joy_script
from ess.sim.point_mission import PointMission, run_point_mission
from ess.sim.sim_robot import Blocker


def simulate(truth: Path, out: Path, config: Config, prior: Path | None, seed: int,
             use_pk: bool = True, progress: bool = True, joy_script: Path | None = None,
             blockers: list[Blocker] = ()) -> str:
    """PK plan (config.planner.sps SPs) on the prior into out/plan unless not use_pk, then
    a mission of at most config.nbs.max_sps scans in the truth, by the robot or, with
    config.mission.mode 'point', by §4.2's point robot; returns why it stopped.
    mission.planner 'frontier': the §4.1 baseline instead (no plan, no prior, no scans).
    joy_script: timed game-pad events (ess.sim.operator_script); blockers: obstacles the
    navigation does not see."""
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise InputError("mission folder exists and is not empty (choose a new one)", path=out)
    events = load_joy_script(joy_script) if joy_script is not None else None
    if config.mission.planner == "frontier":
        given = [name for name, v in (("prior", prior), ("joy script", joy_script),
                                      ("blockers", blockers)) if v]
        if given:
            raise InputError(f"the frontier baseline takes no {' and no '.join(given)} "
                             "(it explores from nothing, without an operator)",
                             field="mission.planner")
        return run_frontier_mission(GroundTruth.load(truth), out, config, seed, progress)
    if config.mission.mode == "point" and (events or blockers):
        raise InputError("an operator script or blockers need a robot that drives "
                         "(mission.mode: robot)", field="mission.mode")
    world = GroundTruth.load(truth)
    pk, parts = [], None
    if use_pk:
        result = run_plan(prior or truth, out / "plan", config, start=world.start_xy,
                          progress=progress)
        pk = [(sp.x, sp.y) for sp in result.plan.scanning_positions]
        parts = result.parts
    if config.mission.mode == "point":  # §4.2's evaluation program: no robot to drive
        return run_point_mission(world, out, config, pk, config.nbs.max_sps, seed, progress,
                                 parts=parts)
    return run_mission(world, out, config, pk, config.nbs.max_sps, seed, progress,
                       joy_events=events, blockers=blockers, parts=parts)


def resume(mission_dir: Path, progress: bool = True) -> str:
    """Goes on with the mission in mission_dir from its last checkpoint (the last scan) to
    its end, as if it had never stopped; returns why it stopped."""
    mission_dir = Path(mission_dir)
    header = checkpoint.read_header(mission_dir)
    kinds = {"robot": SimMission, "point": PointMission}
    if header.get("kind") not in kinds:
        raise InputError(f"checkpoint of a '{header.get('kind')}' mission, which "
                         "`ess simulate --resume` does not go on with", path=mission_dir)
    if header.get("world") is None:
        raise InputError("the mission ran in a world made in memory: it cannot be resumed",
                         path=mission_dir)
    world = GroundTruth.load(header["world"])
    mission = kinds[header["kind"]].resume(mission_dir, world, progress)
    return run_to_end(mission)
