"""Gazebo SDF world -> layout file + templates (the digital twin of an existing sim world).

    read_sdf_world(world)        -> ImportedWorld (placements, centred templates, hall, start)
    import_sdf(world, out_dir)   -> out_dir/layout.csv, out_dir/templates/<model>_<n>.obj

One template per distinct model (+ scale): all its visuals merged in the model frame, then
shifted so its bounding box is centred in x-y with its bottom at z=0, as templates must be.
The placement pose is the instance's world pose composed with that shift, so template ·
placement lands exactly where Gazebo draws the model. Poses compose world · include ·
model · link · visual (see sdf_world, sdf_geometry); Collada units as Gazebo applies them.
"""

from __future__ import annotations

import logging
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from ess.errors import InputError
from ess.fileio import output_folder
from ess.keys import KEY_OFFSET
from ess.world.layout import Layout, Placement, save_layout
from ess.world.sdf_geometry import GeometryBuilder
from ess.world.sdf_model import ModelLibrary, search_paths
from ess.world.sdf_pose import matrix_to_pose, pose_matrix
from ess.world.sdf_start import free_start
from ess.world.sdf_world import Instance, world_instances

log = logging.getLogger(__name__)


@dataclass
class ImportedWorld:
    """What an import produces, before anything is written."""

    placements: list[dict]  # Placement fields: name, x, y, z, roll, pitch, yaw (deg), template
    templates: dict[str, trimesh.Trimesh]  # "templates/<model>_<n>.obj" -> centred mesh
    origin: tuple[float, float, float]
    hall_size: tuple[float, float, float]
    start: tuple[float, float]
    resolution: float


def _stem(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "model"


def _add_template(builder: GeometryBuilder, inst: Instance, templates: dict,
                  world_path: Path) -> tuple[str, np.ndarray] | None:
    """Adds the instance's model mesh, centred, to `templates`: (its name, the centring
    shift in the model frame), or None when the model has nothing to render."""
    mesh = builder.model(inst.model, inst.sdf_path, inst.with_includes)
    if mesh is None:
        log.warning("%s: model '%s' has no visual geometry; not placed", world_path, inst.name)
        return None
    mesh.apply_transform(np.diag([*inst.scale, 1.0]))
    if not np.all(np.isfinite(mesh.vertices)):
        raise InputError(f"model '{inst.name}': its geometry has coordinates that are not finite "
                         "numbers; expected finite sizes, <scale>s and Collada <unit meter>",
                         inst.sdf_path)
    lo, hi = mesh.bounds
    shift = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    mesh.apply_translation(-shift)
    stem, n = _stem(inst.model.get("name") or inst.sdf_path.parent.name), 1
    while f"templates/{stem}_{n}.obj" in templates:  # same model, other content or scale
        n += 1
    templates[f"templates/{stem}_{n}.obj"] = mesh
    return f"templates/{stem}_{n}.obj", shift


def _check_range(mesh: trimesh.Trimesh, name: str, world_path: Path, resolution: float) -> None:
    """The placed model must lie where OctoMap has keys: ±32768 voxels around the origin."""
    limit = KEY_OFFSET * resolution
    lo, hi = mesh.bounds
    if not (np.all(np.isfinite(mesh.bounds)) and np.all(lo > -limit) and np.all(hi < limit)):
        raise InputError(f"model '{name}' reaches from {np.round(lo, 3).tolist()} to "
                         f"{np.round(hi, 3).tolist()} m; at resolution {resolution:g} m a world "
                         f"must lie within ±{limit:g} m of the origin (OctoMap's key range)",
                         world_path)


def read_sdf_world(world_path: str | os.PathLike, resolution: float = 0.1,
                   model_paths: Sequence[str | os.PathLike] = (),
                   honour_up_axis: bool = False) -> ImportedWorld:
    """Reads a world and everything it includes; InputError names the file at fault."""
    world_path = Path(world_path)
    if not (isinstance(resolution, (int, float)) and math.isfinite(resolution) and resolution > 0):
        raise InputError(f"resolution {resolution!r}: expected a positive number of metres",
                         field="resolution")
    paths = search_paths(world_path, model_paths)
    # URIs may name files in the world's folder and the model paths, nowhere else.
    library = ModelLibrary(paths, roots=[world_path.parent, *paths])
    builder = GeometryBuilder(library, honour_up_axis)
    made: dict[tuple, tuple[str, np.ndarray] | None] = {}  # key -> (template, shift)
    templates: dict[str, trimesh.Trimesh] = {}
    placements, placed = [], []
    for inst in world_instances(world_path, library):
        key = inst.key
        if key not in made:
            made[key] = _add_template(builder, inst, templates, world_path)
        if made[key] is None:
            continue
        name, shift = made[key]
        x, y, z, roll, pitch, yaw = matrix_to_pose(inst.world @ pose_matrix(*shift, 0, 0, 0))
        placements.append(dict(name=inst.name, x=x, y=y, z=z, roll=math.degrees(roll),
                               pitch=math.degrees(pitch), yaw=math.degrees(yaw), template=name))
        placed.append(templates[name].copy().apply_transform(
            pose_matrix(x, y, z, roll, pitch, yaw)))
        _check_range(placed[-1], inst.name, world_path, resolution)
    if not placed:
        raise InputError("no renderable geometry: expected models with <visual> meshes or "
                         "shapes (box, cylinder, sphere, plane)", world_path)
    lo = np.min([m.bounds[0] for m in placed], axis=0)
    hi = np.max([m.bounds[1] for m in placed], axis=0)
    # The floor is z=0 unless something (the ground slab) reaches below it.
    origin = (float(lo[0]), float(lo[1]), float(min(0.0, lo[2])))
    # At least one voxel in each axis, so a lone flat plane still makes a valid hall.
    hall_size = tuple(float(max(h - o, resolution)) for h, o in zip(hi, origin))
    start = free_start(placed, lo[:2], hi[:2], resolution)
    return ImportedWorld(placements, templates, origin, hall_size, start, float(resolution))


def write_obj(path: Path, mesh: trimesh.Trimesh) -> None:
    # 10 decimals: 0.1 nm, so placed vertices reproduce the world to far better than 1e-6 m.
    text = trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_color=False,
                                           include_texture=False, digits=10)
    path.write_text(text)


def import_sdf(world_path: str | os.PathLike, out_dir: str | os.PathLike,
               resolution: float = 0.1, model_paths: Sequence[str | os.PathLike] = (),
               honour_up_axis: bool = False) -> Path:
    """Imports a Gazebo world into out_dir (replaced whole, or left untouched on error).

    model_paths are searched before the world's models/ folders and GAZEBO_MODEL_PATH;
    honour_up_axis rotates Y_UP/X_UP Collada files (Gazebo does not, see sdf_geometry).
    Returns the written layout file. shell=False: the world brings its own ground and walls.
    """
    world = read_sdf_world(world_path, resolution, model_paths, honour_up_axis)
    out_dir = Path(out_dir)
    with output_folder(out_dir) as tmp:
        (tmp / "templates").mkdir()
        for name, mesh in world.templates.items():
            write_obj(tmp / name, mesh)
        layout = Layout(hall_size=world.hall_size, origin=world.origin,
                        resolution=world.resolution, start=world.start, shell=False,
                        objects=[Placement(**p) for p in world.placements], base_dir=tmp)
        save_layout(layout, tmp / "layout.csv")
    log.info("imported %s: %d objects, %d templates -> %s", world_path,
             len(world.placements), len(world.templates), out_dir)
    return out_dir / "layout.csv"
