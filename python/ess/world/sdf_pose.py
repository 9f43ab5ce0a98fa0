"""SDF poses and frames: `<pose>` text to 4x4 matrices, and `relative_to` frame graphs.

SDF's rpy is fixed-axis (extrinsic) x-y-z: R = Rz(yaw)·Ry(pitch)·Rx(roll), the same as the
layout's pose convention, so a pose converts to a Placement without reordering angles.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ess.errors import InputError

# Names every scope resolves to its own origin: the model frame (SDF 1.7+) or the world.
ROOT_FRAMES = ("", "__model__", "world")


def pose_matrix(x: float, y: float, z: float, roll: float, pitch: float, yaw: float) -> np.ndarray:
    """4x4 of translate(x, y, z) · Rz(yaw)·Ry(pitch)·Rx(roll); angles in radians."""
    t = np.eye(4)
    t[:3, :3] = Rotation.from_euler("xyz", [roll, pitch, yaw]).as_matrix()
    t[:3, 3] = (x, y, z)
    return t


def matrix_to_pose(t: np.ndarray) -> tuple[float, float, float, float, float, float]:
    """Inverse of pose_matrix: (x, y, z, roll, pitch, yaw) in radians."""
    roll, pitch, yaw = Rotation.from_matrix(t[:3, :3]).as_euler("xyz")
    return (*(float(v) for v in t[:3, 3]), float(roll), float(pitch), float(yaw))


def parse_pose(elem: ET.Element | None, path: Path) -> np.ndarray:
    """The 4x4 of a `<pose>` element; identity when absent or empty.

    Accepts `x y z roll pitch yaw` (radians, or degrees with degrees="true") and, as in
    SDF 1.9, `x y z qx qy qz qw` with rotation_format="quat_xyzw".
    """
    if elem is None or not (elem.text or "").strip():
        return np.eye(4)
    try:
        values = [float(v) for v in elem.text.split()]
    except ValueError:
        raise InputError(f"<pose> '{elem.text.strip()}' is not numbers", path) from None
    quat = elem.get("rotation_format", "euler_rpy").strip() == "quat_xyzw"
    if len(values) != (7 if quat else 6) or not all(math.isfinite(v) for v in values):
        want = "x y z qx qy qz qw" if quat else "x y z roll pitch yaw"
        raise InputError(f"<pose> '{elem.text.strip()}': expected 6 numbers {want}", path)
    t = np.eye(4)
    t[:3, 3] = values[:3]
    if quat:
        if not math.hypot(*values[3:]) > 0:  # also catches a norm that overflows to inf
            raise InputError(f"<pose> '{elem.text.strip()}': the quaternion qx qy qz qw is "
                             "zero; expected a rotation", path)
        t[:3, :3] = Rotation.from_quat(values[3:]).as_matrix()
    else:
        angles = np.array(values[3:])
        if elem.get("degrees", "false").strip().lower() in ("true", "1"):
            angles = np.radians(angles)
        t[:3, :3] = Rotation.from_euler("xyz", angles).as_matrix()
    return t


def pose_of(elem: ET.Element, path: Path) -> tuple[np.ndarray, str | None]:
    """The pose of an element (its `<pose>` child) and the frame it is relative to.

    None means "the default parent". SDF 1.5/1.6's `frame=""` attribute is ignored, as
    Gazebo classic ignores it (it never implemented it; SDF 1.7 replaced it by relative_to).
    """
    child = elem.find("pose")
    if child is None:
        return np.eye(4), None
    ref = child.get("relative_to", "").strip()
    return parse_pose(child, path), (ref or None)


class FrameGraph:
    """Named frames of one scope (a model or the world), resolved to the scope's origin.

    Each entry is a pose and the frame it is relative to (its default parent when the
    element gave none): links and nested models default to the scope origin, a joint to
    its child link, a `<frame>` to what it is attached to.
    """

    def __init__(self, path: Path, scope: str):
        self.path, self.scope = path, scope
        self._entries: dict[str, tuple[np.ndarray, str]] = {}
        self._resolved: dict[str, np.ndarray] = {}

    def add(self, name: str, pose: np.ndarray, relative_to: str | None, default: str = "") -> None:
        self._entries[name] = (pose, relative_to if relative_to is not None else default)

    def resolve(self, name: str, _seen: tuple[str, ...] = ()) -> np.ndarray:
        """The frame `name` in scope coordinates; InputError for unknown names or cycles."""
        if name in ROOT_FRAMES:
            return np.eye(4)
        if name in self._resolved:
            return self._resolved[name]
        if name not in self._entries:
            known = ", ".join(sorted(self._entries)) or "none"
            raise InputError(f"{self.scope}: unknown frame '{name}' (known: {known})", self.path)
        if name in _seen:
            raise InputError(f"{self.scope}: frames form a cycle: {' -> '.join(_seen)}", self.path)
        pose, ref = self._entries[name]
        out = self.resolve(ref, (*_seen, name)) @ pose
        self._resolved[name] = out
        return out

    def place(self, pose: np.ndarray, relative_to: str | None, default: str = "") -> np.ndarray:
        """An anonymous pose (a visual, an include) in scope coordinates."""
        return self.resolve(relative_to if relative_to is not None else default) @ pose


def model_frames(model: ET.Element, path: Path) -> FrameGraph:
    """The frame graph of a `<model>`'s links, frames, joints and nested models."""
    graph = FrameGraph(path, f"model '{model.get('name', '')}'")
    for child in model:
        if child.tag in ("link", "model", "frame", "joint") and child.get("name"):
            pose, ref = pose_of(child, path)
            default = ""
            if child.tag == "frame":
                default = child.get("attached_to", "").strip()
            elif child.tag == "joint":
                default = (child.findtext("child") or "").strip()
            graph.add(child.get("name"), pose, ref, default)
    return graph
