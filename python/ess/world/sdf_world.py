"""The instances of an SDF world: every model it places, with its pose in the world.

An instance is each world-level `<include>` (also one wrapped in a world `<model>`, as the
AWS worlds do: `<model name=X><include>…</include><pose>…</pose></model>`) and each world
`<model>` with visuals of its own. Includes inside a model *file* are part of that model.
A saved world's `<state>` overrides top-level model poses and carries their scale.
"""

from __future__ import annotations

import copy
import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ess.errors import InputError
from ess.world.sdf_model import ModelLibrary, include_pose, read_xml, scale_of
from ess.world.sdf_pose import FrameGraph, model_frames, parse_pose, pose_of

log = logging.getLogger(__name__)


@dataclass
class Instance:
    name: str
    world: np.ndarray  # 4x4: the model frame in the world
    model: ET.Element
    sdf_path: Path  # the file `model` was read from
    with_includes: bool  # False for a world model, whose includes are instances of their own
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))

    @property
    def key(self) -> tuple:
        """Identity of the template: same model content and scale -> same mesh."""
        if not self.with_includes:  # inline: its content without its name and pose
            bare = copy.deepcopy(self.model)
            bare.attrib.pop("name", None)
            for child in bare.findall("pose") + bare.findall("include"):
                bare.remove(child)
            source = ET.tostring(bare)
        else:
            source = str(self.sdf_path)
        return (source, tuple(np.round(self.scale, 12)))


def _has_visuals(model: ET.Element) -> bool:
    return model.find("link/visual") is not None or any(
        _has_visuals(m) for m in model.findall("model"))


def _state(world: ET.Element, path: Path) -> dict[str, tuple[np.ndarray | None, np.ndarray]]:
    """Top-level model name -> (world pose or None, scale) from a saved world's `<state>`."""
    out = {}
    for m in world.findall("state/model"):
        pose = parse_pose(m.find("pose"), path) if m.find("pose") is not None else None
        out[m.get("name", "")] = (pose, scale_of(m.find("scale"), path, "<state> <scale>"))
    return out


def _expand(model: ET.Element, world_t: np.ndarray, name: str, path: Path, lib: ModelLibrary,
            scale: np.ndarray, out: list[Instance]) -> None:
    """Instances inside a world-level (inline) model: its own geometry and its includes."""
    if _has_visuals(model):
        out.append(Instance(name, world_t, model, path, False, scale))
    frames = model_frames(model, path)
    includes = model.findall("include")
    sole = len(includes) == 1 and not _has_visuals(model) and model.find("model") is None
    for inc in includes:
        inner, inner_path, inc_name = lib.include(inc, path)
        t = world_t @ frames.place(*include_pose(inc, inner, path, inner_path))
        # A wrapper around a single include names the instance (the AWS pattern).
        out.append(Instance(name if sole else f"{name}::{inc_name}", t, inner, inner_path, True,
                            scale))
    for nested in model.findall("model"):  # nested inline models may wrap includes too
        t = world_t @ frames.resolve(nested.get("name", ""))
        out.extend(_includes_only(nested, t, f"{name}::{nested.get('name', '')}", path, lib))


def _includes_only(model, world_t, name, path, lib) -> list[Instance]:
    found: list[Instance] = []
    _expand(model, world_t, name, path, lib, np.ones(3), found)
    return [i for i in found if i.with_includes]  # its own geometry is in the parent's mesh


def world_instances(world_path: Path, lib: ModelLibrary) -> list[Instance]:
    """All instances of the world file, with unique names, in file order."""
    root = read_xml(world_path, "an SDF world (.world/.sdf)")
    if root.tag != "sdf":
        raise InputError(f"root element is <{root.tag}>; expected <sdf> with a <world>", world_path)
    world = root.find("world")
    if world is None and root.find("model") is None:
        raise InputError("<sdf> has no <world>; expected an SDF world file", world_path)
    scope = world if world is not None else root  # a bare model file is a one-model world
    state = _state(scope, world_path)
    frames = FrameGraph(world_path, "world")
    entries = []
    for child in scope:
        if child.tag == "model":
            entries.append((child.get("name", "model"), child, None, None))
            frames.add(entries[-1][0], *pose_of(child, world_path))
        elif child.tag == "include":
            inner, inner_path, name = lib.include(child, world_path)
            entries.append((name, child, inner, inner_path))
            frames.add(name, *include_pose(child, inner, world_path, inner_path))
        elif child.tag == "frame" and child.get("name"):
            pose, ref = pose_of(child, world_path)
            frames.add(child.get("name"), pose, ref, child.get("attached_to", "").strip())
        elif child.tag in ("population", "actor"):
            log.warning("%s: <%s> is not imported", world_path, child.tag)
    out: list[Instance] = []
    for name, elem, inner, inner_path in entries:
        pose, scale = state.get(name, (None, np.ones(3)))
        t = pose if pose is not None else frames.resolve(name)
        if inner is not None:
            out.append(Instance(name, t, inner, inner_path, True, scale))
        else:
            _expand(elem, t, name, world_path, lib, scale, out)
    seen: dict[str, int] = {}
    for inst in out:  # Gazebo refuses duplicate names; we keep both, renamed
        seen[inst.name] = seen.get(inst.name, 0) + 1
        if seen[inst.name] > 1:
            log.warning("%s: duplicate instance name '%s'", world_path, inst.name)
            inst.name = f"{inst.name}_{seen[inst.name]}"
    return out
