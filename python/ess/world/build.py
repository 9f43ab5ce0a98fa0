"""Layout file -> world folder (appendix A.3): the files every later stage reads.

out_dir/ scene.obj  reference.ply  model.bt  reference_index.npz  truth.npz  objects.csv
         world.sdf  meshes/  topview.png
(reference_index.npz: what the simulator derives from reference.ply and model.bt, computed
once here rather than at the first scan of every mission; see ess.sim.reference_index.)
Everything is written into a temporary folder that replaces out_dir only when all stages
succeeded, so a failed or interrupted build leaves no partial folder and an old one intact.
"""

from __future__ import annotations

import csv
import logging
import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ess.errors import InputError
from ess.fileio import atomic_path, output_folder
from ess.keys import pack_keys, unpack_keys
from ess.world import reference, sdf_export, topview
from ess.world import scene as scene_mod
from ess.world import truth as truth_mod

log = logging.getLogger(__name__)
DEFAULT_DENSITY = 10_000.0  # points/m² = 1 point/cm², as the thesis sampled its templates
OBJECTS_COLUMNS = ["name", "template", "kind", "x", "y", "z", "roll", "pitch", "yaw", "shifted",
                   "dx", "dy", "dz", "dyaw", "voxels"]
STAGES = ["templates", "scene", "scene.obj", "reference.ply", "voxelize", "model.bt",
          "reference_index.npz", "truth.npz", "objects.csv", "world.sdf", "topview.png"]


def load_templates(layout, layout_path=None) -> dict:
    """Each template the layout uses, loaded once; failures name the layout file."""
    from ess.world.templates import load_template

    out = {}
    for name in dict.fromkeys(p.template for p in layout.objects):
        try:
            out[name] = load_template(name, layout.base_dir)
        except InputError:
            raise
        except Exception as e:  # trimesh raises many kinds; the user needs the template's name
            raise InputError(f"cannot load template '{name}': {e}",
                             path=layout_path, field="template") from e
    return out


def voxelize(scene: scene_mod.Scene, resolution: float) -> tuple[np.ndarray, dict[int, int]]:
    """Occupied keys of the whole scene (unique, (M,3) int32) and each part's voxel count."""
    from ess import _core

    packed, per_part = [], {}
    for part in scene.parts:
        keys = _core.voxelize_triangles(np.ascontiguousarray(part.vertices, np.float64),
                                        np.ascontiguousarray(part.faces, np.int64), resolution)
        per_part[part.id] = len(keys)  # unique within a part; parts may share voxels
        packed.append(pack_keys(keys))  # one int64 each, for a fast unique
    allkeys = np.unique(np.concatenate(packed)) if packed else np.zeros(0, np.int64)
    return unpack_keys(allkeys).astype(np.int32), per_part


def write_scene_obj(path: str | os.PathLike, scene: scene_mod.Scene) -> None:
    """The scene as OBJ with one `o` group per object / shell part (names kept for viewers)."""
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        offset = 1
        for part in scene.parts:
            f.write(f"o {part.name.replace(' ', '_')}\n")
            np.savetxt(f, part.vertices, fmt="v %.6f %.6f %.6f")
            np.savetxt(f, part.faces + offset, fmt="f %d %d %d")
            offset += len(part.vertices)


def write_objects_csv(path: str | os.PathLike, scene: scene_mod.Scene, voxels: dict) -> None:
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(OBJECTS_COLUMNS)
        for obj in scene.objects:
            pl = obj.placement
            shift = pl.shift if pl.shift is not None else (0.0, 0.0, 0.0, 0.0)
            w.writerow([pl.name, pl.template, obj.kind, *(f"{v:.6g}" for v in (
                pl.x, pl.y, pl.z, pl.roll, pl.pitch, pl.yaw)), int(pl.shift is not None),
                *(f"{v:.6g}" for v in shift), voxels[obj.id]])


def build_world(layout, out_dir: str | os.PathLike, resolution: float | None = None,
                density: float | None = None, seed: int = 0, progress: bool = True) -> dict:
    """Builds the world folder from a layout (path or Layout); returns a report dict."""
    from ess.maps import OccupancyMap
    from ess.world.layout import load_layout, validate

    t_start = time.perf_counter()
    layout_path = None
    if not hasattr(layout, "objects"):
        layout_path = Path(layout)
        layout = load_layout(layout_path)
    else:
        validate(layout)  # a Layout built in code gets the same checks as a file
    res = float(resolution if resolution is not None else layout.resolution)
    density = float(density if density is not None else DEFAULT_DENSITY)
    if not res > 0:
        raise InputError(f"resolution must be > 0 m, got {res}", field="resolution")
    if not density > 0:
        raise InputError(f"density must be > 0 points/m², got {density}", field="density")
    rng = np.random.default_rng(seed)
    out_dir = Path(out_dir)
    timings: dict[str, float] = {}
    bar = tqdm(total=len(STAGES), desc="build world", unit="stage", file=sys.stderr,
               disable=not progress, leave=False)

    @contextmanager
    def stage(name: str):
        bar.set_postfix_str(name)
        t0 = time.perf_counter()
        yield
        timings[name] = round(time.perf_counter() - t0, 3)
        log.debug("%s: %.2f s", name, timings[name])
        bar.update()

    try:
        with output_folder(out_dir) as tmp:
            with stage("templates"):
                templates = load_templates(layout, layout_path)
            with stage("scene"):
                scn = scene_mod.build_scene(layout, templates)
                vertices, faces, face_id, sampled = scn.arrays()
            with stage("scene.obj"):
                write_scene_obj(tmp / "scene.obj", scn)
            with stage("reference.ply"):
                pts, ids = reference.sample_surface(vertices, faces, density, rng, face_id,
                                                     sampled, resolution=res)
                reference.write_ply(tmp / "reference.ply", pts, ids)
                areas = reference.face_areas(vertices, faces)
                n_points = len(pts)
                del pts, ids  # up to ~10^7 points: free them before voxelizing
            with stage("voxelize"):
                keys, part_voxels = voxelize(scn, res)
            with stage("model.bt"):
                model = OccupancyMap(res)
                model.set_occupied_keys(keys)
                model.write(tmp / "model.bt")
            with stage("reference_index.npz"):
                from ess.sim.reference_index import write_reference_index

                write_reference_index(tmp)
            with stage("truth.npz"):
                lo = np.asarray(layout.origin, float)
                grid = truth_mod.build_truth(keys, res, lo, lo + np.asarray(layout.hall_size),
                                             layout.start, layout_path=layout_path)
                grid.save(tmp / "truth.npz")
            with stage("objects.csv"):
                write_objects_csv(tmp / "objects.csv", scn, part_voxels)
            with stage("world.sdf"):
                sdf_export.export_sdf(scn, tmp)
            with stage("topview.png"):
                topview.plot_topview(scn, layout, tmp / "topview.png",
                                     title=layout_path.stem if layout_path else None)
            sizes = {str(p.relative_to(tmp)): p.stat().st_size
                     for p in sorted(tmp.rglob("*")) if p.is_file()}
    finally:
        bar.close()
    timings["total"] = round(time.perf_counter() - t_start, 3)
    kinds: dict[str, int] = {}
    for o in scn.objects:
        kinds[o.kind] = kinds.get(o.kind, 0) + 1
    return {
        "out_dir": str(out_dir), "resolution": res, "density": density, "seed": seed,
        "counts": {
            "objects": len(scn.objects), "templates": len(templates), "kinds": kinds,
            "shell_parts": len(scn.shell), "vertices": int(len(vertices)),
            "faces": int(len(faces)), "surface_area_m2": round(float(areas.sum()), 3),
            "sampled_area_m2": round(float(areas[sampled].sum()), 3),
            "reference_points": int(n_points),
            "model_voxels": int(len(keys)), "truth_shape": list(grid.labels.shape),
            "truth": grid.counts(),
        },
        "timings_s": timings, "sizes_bytes": sizes,
    }

