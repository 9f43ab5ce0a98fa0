"""Finding Gazebo models and files: model paths, `model.config`, `model://` and file URIs."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ess.errors import InputError
from ess.world.paths import confined
from ess.world.sdf_pose import pose_of

# Environment variables Gazebo classic, Ignition and gz-sim read model folders from.
MODEL_PATH_VARS = ("GAZEBO_MODEL_PATH", "IGN_GAZEBO_RESOURCE_PATH", "GZ_SIM_RESOURCE_PATH")
_MAX_DEPTH = 32  # includes nest deeper than this only when a model includes itself


def read_xml(path: Path, expected: str) -> ET.Element:
    """The root element of an XML file; InputError naming the file if it is not XML."""
    try:
        return ET.parse(path).getroot()
    except FileNotFoundError:
        raise InputError(f"file not found; expected {expected}", path) from None
    except (ET.ParseError, UnicodeDecodeError, ValueError) as err:
        raise InputError(f"not an XML file ({err}); expected {expected}", path) from None
    except OSError as err:
        raise InputError(f"cannot read ({err.strerror}); expected {expected}", path) from None


def search_paths(world_path: Path, model_paths: Sequence[str | os.PathLike] = ()) -> list[Path]:
    """Folders searched for `model://NAME`, first match wins.

    Order: the caller's `model_paths`, then `models/` beside the world file and beside its
    folder (the usual `worlds/` + `models/` package layout), then the environment's model
    path variables, as Gazebo itself would use them.
    """
    found = [Path(p) for p in model_paths]
    found += [world_path.parent / "models", world_path.parent.parent / "models"]
    for var in MODEL_PATH_VARS:
        found += [Path(p) for p in os.environ.get(var, "").split(os.pathsep) if p]
    unique: list[Path] = []
    for p in found:
        if p.is_dir() and p.resolve() not in unique:
            unique.append(p.resolve())
    return unique


def _version_key(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(v) for v in text.strip().split("."))
    except ValueError:
        return (0,)


def _is(path: Path, test: str) -> bool:
    try:
        return getattr(path, test)()
    except (OSError, ValueError):  # a name too long for the file system, a NUL byte
        return False


class ModelLibrary:
    """Resolves includes and URIs against model paths; reads each model file once.

    Every file a URI, an include or a model.config names must lie inside `roots` (the world's
    folder and the model paths; see ess.world.paths): others are refused, not read.
    """

    def __init__(self, paths: list[Path], roots: Sequence[Path] | None = None):
        self.paths = paths
        self.roots = list(paths if roots is None else roots)
        self._models: dict[Path, ET.Element] = {}

    def model_dir(self, name: str, referrer: Path, element: str) -> Path:
        for root in self.paths:
            cand = root / name
            if _is(cand / "model.config", "is_file") or _is(cand / "model.sdf", "is_file"):
                return cand
        searched = ", ".join(str(p) for p in self.paths) or "no existing model folder"
        raise InputError(
            f"{element}: model '{name}' not found; expected a folder {name}/ with model.config "
            f"in the model paths (searched: {searched}; add model_paths or GAZEBO_MODEL_PATH)",
            referrer,
        )

    def resolve(self, uri: str, referrer: Path, element: str) -> Path:
        """A file or folder URI: model://NAME/..., package://NAME/..., file://, or a path
        (relative paths are relative to the SDF file that names them, as in Gazebo)."""
        uri = uri.strip()
        for scheme in ("model://", "package://"):
            if uri.startswith(scheme):
                name, _, rest = uri[len(scheme) :].partition("/")
                path = self.model_dir(name, referrer, element) / rest
                break
        else:
            if "://" in uri and not uri.startswith("file://"):
                raise InputError(f"{element}: cannot fetch '{uri}'; expected a local file",
                                 referrer)
            path = Path(uri.removeprefix("file://"))
            path = path if path.is_absolute() else referrer.parent / path
        confined(path, self.roots, source=referrer, what=f"{element}: '{uri}'")
        if not _is(path, "exists"):
            raise InputError(f"{element}: '{uri}' resolves to {path}, which does not exist",
                             referrer)
        return path

    def model_file(self, folder: Path) -> Path:
        """The SDF file of a model folder: the highest `<sdf version>` its model.config lists."""
        config = folder / "model.config"
        if not config.is_file():
            return folder / "model.sdf"
        entries = read_xml(config, "a Gazebo model.config").findall("sdf")
        if not entries:
            return folder / "model.sdf"
        best = max(entries, key=lambda e: _version_key(e.get("version", "0")))
        text = (best.text or "model.sdf").strip()
        return confined(folder / text, self.roots, source=config,
                        what=f"<sdf>{text}</sdf>")

    def load(self, sdf_path: Path, referrer: Path) -> ET.Element:
        """The `<model>` element of a model file (read once)."""
        if sdf_path not in self._models:
            root = read_xml(sdf_path, "an SDF model file")
            model = root if root.tag == "model" else root.find("model")
            if root.tag not in ("sdf", "model") or model is None:
                raise InputError(f"no <model> in <{root.tag}>; expected <sdf><model>", sdf_path)
            self._models[sdf_path] = model
        return self._models[sdf_path]

    def include(self, inc: ET.Element, referrer: Path,
                depth: int = 0) -> tuple[ET.Element, Path, str]:
        """An `<include>`'s model element, its file, and its instance name."""
        if depth > _MAX_DEPTH:
            raise InputError("includes nest too deep (does a model include itself?)", referrer)
        uri = (inc.findtext("uri") or "").strip()
        if not uri:
            raise InputError("<include> without <uri>; expected model://NAME", referrer)
        target = self.resolve(uri, referrer, f"<include> <uri>{uri}</uri>")
        sdf_path = self.model_file(target) if _is(target, "is_dir") else target
        if not _is(sdf_path, "is_file"):
            raise InputError(f"<include> {uri}: model file {sdf_path} does not exist", referrer)
        model = self.load(sdf_path, referrer)
        name = (inc.findtext("name") or "").strip() or model.get("name", sdf_path.parent.name)
        return model, sdf_path, name


def include_pose(inc: ET.Element, model: ET.Element, inc_path: Path, model_path: Path):
    """(pose, relative_to) of an included model: the include's `<pose>` replaces the
    model file's own pose (SDF include semantics); without one, the model's pose holds."""
    if inc.find("pose") is not None:
        return pose_of(inc, inc_path)
    pose, _ = pose_of(model, model_path)
    return pose, None


def scale_of(elem: ET.Element | None, path: Path, what: str) -> np.ndarray:
    """A `<scale>`-like `x y z` vector (default 1 1 1); non-zero finite numbers only."""
    text = (elem.text or "").strip() if elem is not None else ""
    if not text:
        return np.ones(3)
    try:
        vals = np.array([float(v) for v in text.split()])
    except ValueError:
        vals = np.array([])
    if vals.shape != (3,) or not np.all(np.isfinite(vals)) or np.any(vals == 0):
        raise InputError(f"{what} '{text}': expected 3 non-zero numbers", path)
    return vals
