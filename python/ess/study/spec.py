"""STUDY.yaml -> a validated Study: the variant sweeps of thesis chapter 4 (§4.2.2, §4.2.3, §4.3).

Format (every key but `name`, `world` and one of `axes`/`variants` is optional)::

    name: pk_variants                 # a word: it names the plots
    world: ../worlds/factory_hall.csv # a layout file (built once into DIR/worlds/) or a built
                                      #   world folder; relative to this YAML file (or the cwd)
    density: 400                      # reference points/m² when building the layout
    prior: null                       # the PK phase's prior; default: the undisturbed world
    config: {nbs: {max_sps: 30}}      # config sections applied to every run
    axes:                             # the cartesian product of all axes
      planner.dims: [2, 3]            #   any dotted config key: a list of values
      tls: [BLK360-0.05, BLK360-0.11] #   a section name: a list of scanner presets
      angular:                        #   any other name: labelled sets of overrides
        Ang comb 0: {tls.angular_step_deg: 0.1, lidar.h_step_deg: 0.2}
        Ang comb 1: {tls.angular_step_deg: 0.1, lidar.angular_step_deg: 1.0}
      disturbance: [none, small, medium, big, thesis9]
      pk: [true, false]
    variants:                         # an explicit list of labelled overrides, crossed with the
      - {label: no prior, pk: false}  #   axes (as if it were an axis named 'variant')
      - {label: 8/22, planner.sps: 8}
    seeds: [0, 1, 2]                  # every combination runs once per seed (default [0])
    exclude:                          # combinations to skip (axis: value, or variant: label)
      - {planner.parts: 1, planner.first: best}
    evaluate: {after: [25, 30, 35, 40]}  # `ess evaluate` of each mission against its truth,
                                      #   the prior as the twin (true: after all scans only)

Two keys are special wherever overrides are given. `disturbance`: the truth is the world
disturbed by Table 4.3's version (small, medium, big) or by §4.1.2's nine explicit shifts
(thesis9), seeded by the run's seed; the prior stays the undisturbed world. `pk: false`: no
prior knowledge (no PK phase, NBS from the start).
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ess.config import SECTIONS, load_config
from ess.errors import InputError
from ess.study.axes import (
    DISTURBANCES,
    SPECIAL,
    VARIANT,
    Axis,
    bare_message,
    check_overrides,
    parse_axis,
    parse_evaluate,
    parse_exclude,
    parse_seeds,
    parse_variants,
)
from ess.yaml_input import read_yaml

__all__ = ["DISTURBANCES", "SPECIAL", "VARIANT", "Axis", "Run", "Study", "load_study"]
_TOP = {"name", "world", "density", "prior", "config", "axes", "variants", "seeds", "exclude",
        "evaluate"}
_NAME = re.compile(r"[A-Za-z0-9_.-]+")


@dataclass(frozen=True)
class Run:
    """One mission of a study: the axis values (labels), the overrides they make and the seed."""

    values: dict  # axis name -> value (label)
    overrides: dict  # dotted config key -> value, the study's config first, specials removed
    disturbance: str
    pk: bool
    seed: int
    set_by_variant: dict = field(default_factory=dict)  # dotted keys the variant set


@dataclass(frozen=True)
class Study:
    path: Path  # the YAML file (errors name it)
    name: str
    world: Path
    density: float
    prior: Path | None
    config: dict  # dotted overrides of every run
    axes: tuple[Axis, ...]
    seeds: tuple[int, ...]
    exclude: tuple[dict, ...]
    evaluate: tuple[int, ...] | None = None  # None: no evaluation; else the --after counts

    def runs(self) -> list[Run]:
        """Every combination of the axes, once per seed, the excluded ones left out."""
        out = []
        for combo in itertools.product(*(range(len(a.values)) for a in self.axes)):
            values = {a.name: a.values[i] for a, i in zip(self.axes, combo)}
            if any(all(values[k] == v for k, v in rule.items()) for rule in self.exclude):
                continue
            merged = dict(self.config)
            by_variant = {}
            for a, i in zip(self.axes, combo):
                merged.update(a.overrides[i])
                if a.name == VARIANT:
                    by_variant = {k: v for k, v in a.overrides[i].items() if k not in SPECIAL}
            disturbance = merged.pop("disturbance", "none")
            pk = merged.pop("pk", True)
            # The run's seed seeds the PK plan's SPC offsets too (as `ess simulate --seed`),
            # unless the study fixes planner.seed.
            out += [Run(values, {**merged, "planner.seed": merged.get("planner.seed", seed)},
                        disturbance, pk, seed, by_variant) for seed in self.seeds]
        return out


def _resolve(path: Any, base: Path, yaml_path: Path, key: str) -> Path:
    if not isinstance(path, str) or not path:
        raise InputError(f"expected a path, got {path!r}", path=yaml_path, field=key)
    p = Path(path).expanduser()
    for candidate in ([p] if p.is_absolute() else [base / p, Path.cwd() / p]):
        if candidate.exists():
            return candidate.resolve()
    raise InputError(f"no such file or folder '{path}' (relative to {base} or the current "
                     "folder)", path=yaml_path, field=key)


def _flatten_config(data: Any, yaml_path: Path) -> dict:
    """{'nbs': {'max_sps': 30}, 'tls': 'BLK360-0.11'} -> {'nbs.max_sps': 30, 'tls': ...}."""
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise InputError("expected a mapping of config sections", path=yaml_path, field="config")
    out = {}
    for section, value in data.items():
        if section not in SECTIONS:
            raise InputError(f"unknown section; valid sections: {', '.join(SECTIONS)}",
                             path=yaml_path, field=f"config.{section}")
        if isinstance(value, dict):
            if "preset" in value:  # the preset first: the other keys refine it
                out[f"{section}.preset"] = value["preset"]
            out.update({f"{section}.{k}": v for k, v in value.items() if k != "preset"})
        else:
            out[section] = value
    return out


def load_study(path: str | Path) -> Study:
    """The study in `path`, every run's config already loaded once (a typo fails now, not
    hours into the sweep). InputError names the file and the key."""
    path = Path(path)
    data = read_yaml(path, "study file")
    if not isinstance(data, dict):
        raise InputError("expected a mapping (name, world, axes, ...)", path=path)
    unknown = sorted(set(map(str, data)) - _TOP)
    if unknown:
        raise InputError(f"unknown key; valid keys: {', '.join(sorted(_TOP))}", path=path,
                         field=unknown[0])
    name = data.get("name")
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise InputError(f"expected a name of letters, digits, _ . -, got {name!r}", path=path,
                         field="name")
    base_dir = path.resolve().parent
    if "world" not in data:
        raise InputError("missing key: a layout file or a built world folder", path=path,
                         field="world")
    world = _resolve(data["world"], base_dir, path, "world")
    prior = None if data.get("prior") is None else _resolve(data["prior"], base_dir, path,
                                                            "prior")
    density = data.get("density", 400.0)
    if not (isinstance(density, (int, float)) and not isinstance(density, bool)
            and math.isfinite(density) and density > 0):
        raise InputError(f"expected a number > 0, got {density!r}", path=path, field="density")
    config = _flatten_config(data.get("config"), path)
    check_overrides({}, config, path, "config")
    axes_data = data.get("axes") or {}
    if not isinstance(axes_data, dict):
        raise InputError("expected a mapping {axis: values}", path=path, field="axes")
    if VARIANT in axes_data:
        raise InputError(f"'{VARIANT}' is the axis of the variants list; use variants:",
                         path=path, field=f"axes.{VARIANT}")
    axes = [parse_axis(str(k), v, config, path) for k, v in axes_data.items()]
    if data.get("variants") is not None:
        axes.insert(0, parse_variants(data["variants"], config, path))
    if not axes:
        raise InputError("nothing to sweep: give axes or variants", path=path, field="axes")
    seeds = parse_seeds(data.get("seeds"), path)
    exclude = parse_exclude(data.get("exclude"), tuple(axes), path)
    study = Study(path, name, world, float(density), prior, config, tuple(axes), seeds, exclude,
                  parse_evaluate(data.get("evaluate"), path))
    _check_runs(study)
    return study


def _check_runs(study: Study) -> None:
    """Each combination loads (e.g. planner.dims 2 with an axis setting visibility 'tls')."""
    runs = study.runs()
    if not runs:
        raise InputError("every combination is excluded", path=study.path, field="exclude")
    if any(r.disturbance != "none" for r in runs) and not study.world.is_file():
        raise InputError("a disturbance needs a layout file to disturb, not a built world "
                         "folder", path=study.path, field="world")
    seen = set()
    for run in runs:
        key = repr(sorted((k, v) for k, v in run.overrides.items() if k != "planner.seed"))
        if key in seen:
            continue
        seen.add(key)
        try:
            load_config(overrides=run.overrides)
        except InputError as err:
            combo = ", ".join(f"{k}={v}" for k, v in run.values.items())
            raise InputError(f"the combination {combo}: {bare_message(err)}", path=study.path,
                             field=err.field) from None
