"""`ess plan` as one call: prior file -> plan folder (plan.yaml, plan.csv, plan.png)."""

from __future__ import annotations

from pathlib import Path

from ess.config import Config, save_config
from ess.errors import InputError
from ess.fileio import output_folder
from ess.planning.pk import PkResult, run_pk
from ess.planning.plot import plot_plan
from ess.planning.prior import load_prior
from ess.planning.report import write_plan


def run_plan(prior_path: Path, out: Path, config: Config, start=None,
             progress: bool = True) -> PkResult:
    """Plans and writes plan.yaml, plan.csv, plan.png and config.yaml into `out`."""
    prior = load_prior(prior_path, floor_z=config.planner.floor_z,
                       z_band=tuple(config.planner.z_band), start=start)
    start_xy = tuple(start) if start is not None else prior.start_xy
    if start_xy is None:
        raise InputError("no start position: give --start X Y in the map frame",
                         path=prior_path, field="--start")
    result = run_pk(prior, config, start_xy, progress=progress)
    with output_folder(out) as tmp:
        write_plan(result.plan, tmp)
        plot_plan(result.plan, result.grid, result.seen_cells, tmp / "plan.png",
                  title=f"{Path(prior_path).name}: {len(result.plan.scanning_positions)} SPs")
        save_config(config, tmp / "config.yaml")
    return result
