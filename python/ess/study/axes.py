"""The swept aspects of a study: axes, the variants list, seeds, exclusions, and the checks
that make every bad key or value fail with the YAML file and the key named (see spec.py)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ess.config import SECTIONS, load_config
from ess.errors import InputError
from ess.world.disturb import THESIS_VERSIONS

DISTURBANCES = ("none", *THESIS_VERSIONS, "thesis9")
SPECIAL = ("disturbance", "pk")
VARIANT = "variant"  # the axis the `variants:` list becomes


@dataclass(frozen=True)
class Axis:
    """One swept aspect. `values` are the labels shown (a config value or a set's label);
    `overrides[i]` is what value i sets. `named`: labelled sets, not one config key."""

    name: str
    values: tuple
    overrides: tuple[dict, ...]
    named: bool


def bare_message(err: InputError) -> str:
    """load_config's message without its 'command line: field ...:' prefix."""
    text = str(err)
    prefix = ": ".join(p for p in (str(err.path) if err.path is not None else None,
                                   f"field '{err.field}'" if err.field else None) if p)
    return text[len(prefix) + 2:] if prefix and text.startswith(prefix) else text


def _check_special(key: str, value: Any, yaml_path: Path, where: str) -> None:
    if key == "disturbance" and value not in DISTURBANCES:
        raise InputError(f"expected one of {', '.join(DISTURBANCES)}, got {value!r}",
                         path=yaml_path, field=where)
    if key == "pk" and not isinstance(value, bool):
        raise InputError(f"expected true or false, got {value!r}", path=yaml_path, field=where)


def check_overrides(base: dict, extra: dict, yaml_path: Path, where: str) -> None:
    """extra on top of base must load: a bad key or value is named where the YAML sets it."""
    for key, value in extra.items():
        if key in SPECIAL:
            _check_special(key, value, yaml_path, f"{where}.{key}" if where else key)
        elif key.partition(".")[0] not in SECTIONS:
            raise InputError(f"unknown key (expected section.key with a section of "
                             f"{', '.join(SECTIONS)}, or {' or '.join(SPECIAL)})",
                             path=yaml_path, field=f"{where}.{key}" if where else key)
    try:
        load_config(overrides={**base, **{k: v for k, v in extra.items() if k not in SPECIAL}})
    except InputError as err:
        key = err.field or ""
        raise InputError(bare_message(err), path=yaml_path,
                         field=f"{where}.{key}" if where and key else where or key) from None


def _override_set(data: Any, yaml_path: Path, where: str) -> dict:
    if not isinstance(data, dict) or not data:
        raise InputError("expected a mapping of dotted config keys to values", path=yaml_path,
                         field=where)
    return {str(k): v for k, v in data.items()}


def parse_axis(name: str, data: Any, base: dict, yaml_path: Path) -> Axis:
    where = f"axes.{name}"
    dotted = name in SPECIAL or name.partition(".")[0] in SECTIONS
    if dotted:
        if not isinstance(data, list) or not data:
            raise InputError("expected a non-empty list of values", path=yaml_path, field=where)
        sets = [{name: v} for v in data]
        values = tuple(data)
    else:
        if not isinstance(data, dict) or not data:
            raise InputError(f"'{name}' is no config key: expected labelled override sets "
                             "({label: {section.key: value}})", path=yaml_path, field=where)
        values = tuple(str(k) for k in data)
        sets = [_override_set(v, yaml_path, f"{where}.{k}") for k, v in data.items()]
    if len(set(map(repr, values))) < len(values):
        raise InputError("values repeat", path=yaml_path, field=where)
    for i, (value, overrides) in enumerate(zip(values, sets)):
        if name in SPECIAL:
            _check_special(name, value, yaml_path, where)
        elif dotted:
            try:
                load_config(overrides={**base, **overrides})
            except InputError as err:
                raise InputError(f"value {i + 1} ({value!r}): {bare_message(err)}", path=yaml_path,
                                 field=where) from None
        else:
            check_overrides(base, overrides, yaml_path, f"{where}.{value}")
    return Axis(name, values, tuple(sets), not dotted)


def parse_variants(data: Any, base: dict, yaml_path: Path) -> Axis:
    if not isinstance(data, list) or not data:
        raise InputError("expected a non-empty list of labelled override sets", path=yaml_path,
                         field="variants")
    labels, sets = [], []
    for i, item in enumerate(data):
        where = f"variants[{i}]"
        item = dict(_override_set(item, yaml_path, where))
        label = item.pop("label", None)
        if not isinstance(label, str) or not label:
            raise InputError("expected a 'label' (text)", path=yaml_path, field=f"{where}.label")
        if label in labels:
            raise InputError(f"label '{label}' repeats", path=yaml_path, field=f"{where}.label")
        check_overrides(base, item, yaml_path, where)
        labels.append(label)
        sets.append(item)
    return Axis(VARIANT, tuple(labels), tuple(sets), True)


def parse_seeds(data: Any, yaml_path: Path) -> tuple[int, ...]:
    if data is None:
        return (0,)
    ok = (isinstance(data, list) and data and len(set(data)) == len(data)
          and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in data))
    if not ok:
        raise InputError(f"expected a list of different integers >= 0, got {data!r}",
                         path=yaml_path, field="seeds")
    return tuple(data)


def parse_evaluate(data: Any, yaml_path: Path) -> tuple[int, ...] | None:
    """`evaluate:` None/false: no evaluation; true: `ess evaluate` after the mission; a mapping
    {after: [25, 30, 35, 40]}: also after the first k scans (Table 4.7)."""
    if data is None or data is False:
        return None
    if data is True:
        return ()
    after = data.get("after") if isinstance(data, dict) else None
    ok = (isinstance(data, dict) and set(data) <= {"after"} and isinstance(after, list)
          and all(isinstance(k, int) and not isinstance(k, bool) and k >= 1 for k in after))
    if not ok:
        raise InputError(f"expected true or {{after: [scan counts >= 1]}}, got {data!r}",
                         path=yaml_path, field="evaluate")
    return tuple(sorted(set(after)))


def parse_exclude(data: Any, axes: tuple[Axis, ...], yaml_path: Path) -> tuple[dict, ...]:
    if data is None:
        return ()
    if not isinstance(data, list):
        raise InputError("expected a list of {axis: value} mappings", path=yaml_path,
                         field="exclude")
    by_name = {a.name: a for a in axes}
    rules = []
    for i, rule in enumerate(data):
        where = f"exclude[{i}]"
        if not isinstance(rule, dict) or not rule:
            raise InputError("expected a mapping {axis: value}", path=yaml_path, field=where)
        for key, value in rule.items():  # a typo here would silently exclude nothing
            if key not in by_name:
                raise InputError(f"no such axis; axes: {', '.join(by_name)}", path=yaml_path,
                                 field=f"{where}.{key}")
            if not any(type(v) is type(value) and v == value for v in by_name[key].values):
                raise InputError(f"{value!r} is none of the axis' values "
                                 f"{list(by_name[key].values)}", path=yaml_path,
                                 field=f"{where}.{key}")
        rules.append(dict(rule))
    return tuple(rules)
