"""The layout file (the configuration file of thesis Fig. A.3): the hall and one pose per object.

CSV: optional comment lines (`# text`, see `save_layout`), header lines `# hall: sx sy sz`,
`# origin: x y z` (optional), `# resolution: r`, `# start: x y`, `# shell: true|false`
(optional), then `name,x,y,z,roll,pitch,yaw,template`
and optionally `,dx,dy,dz,dyaw` (only written when some object was moved by `disturb`: the pose
is then the moved pose, the shift says by how much). Angles in degrees, roll-pitch-yaw about
the fixed x, y, z axes (as in SDF/URDF). YAML: {hall: {size, origin, resolution, start,
shell}, objects: [{name, x, y, z, roll, pitch, yaw, template, shift?}]}.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from trimesh.transformations import euler_matrix

from ..errors import InputError
from ..fileio import atomic_path
from .paths import confined
from .templates import (
    is_mesh_path,
    resolve_mesh_path,
    template_exists,
    template_kind,
    template_names,
)

POSE_FIELDS = ("x", "y", "z", "roll", "pitch", "yaw")
COLUMNS = ("name",) + POSE_FIELDS + ("template",)
SHIFT_COLUMNS = ("dx", "dy", "dz", "dyaw")
HEADER_SIZES = {"hall": 3, "origin": 3, "resolution": 1, "start": 2, "shell": 1}
REQUIRED_HEADER = ("hall", "resolution", "start")
SUFFIXES = (".csv", ".yaml", ".yml")


@dataclass(frozen=True)
class Placement:
    """One object: its pose in the world frame and the template it instances."""

    name: str
    x: float
    y: float
    z: float
    roll: float
    pitch: float
    yaw: float
    template: str
    shift: tuple[float, float, float, float] | None = None  # (dx, dy, dz, dyaw_deg)

    def matrix(self) -> np.ndarray:
        """4x4 pose: translate(x, y, z) . Rz(yaw) . Ry(pitch) . Rx(roll)."""
        m = euler_matrix(*np.radians([self.roll, self.pitch, self.yaw]), axes="sxyz")
        m[:3, 3] = (self.x, self.y, self.z)
        return m

    @property
    def kind(self) -> str:
        return template_kind(self.template)


@dataclass
class Layout:
    """A hall spanning origin .. origin + hall_size, a robot start, and the objects in it."""

    hall_size: tuple[float, float, float]
    resolution: float
    start: tuple[float, float]
    objects: list[Placement] = field(default_factory=list)
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    shell: bool = True  # the builder adds floor, four walls and a roof
    base_dir: Path = field(default_factory=Path.cwd)  # template mesh paths are relative to it

    def names(self) -> list[str]:
        return [o.name for o in self.objects]

    def get(self, name: str) -> Placement:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(name)


def validate(layout: Layout, path=None, rows: list[int] | None = None,
             header_rows: dict[str, int] | None = None) -> Layout:
    """Checks a layout's values; `rows` (`header_rows`) are the file lines of the objects (of
    the header keys), so messages can point at them."""
    hrow = (header_rows or {}).get
    if any(not math.isfinite(v) or v <= 0 for v in layout.hall_size):
        raise InputError(f"hall size must be three positive numbers, got {layout.hall_size}",
                         path=path, row=hrow("hall"), field="hall")
    if not math.isfinite(layout.resolution) or layout.resolution <= 0:
        raise InputError(f"resolution must be positive, got {layout.resolution}", path=path,
                         row=hrow("resolution"), field="resolution")
    lo, size = layout.origin, layout.hall_size
    if not all(lo[i] < layout.start[i] < lo[i] + size[i] for i in (0, 1)):
        raise InputError(f"start {layout.start} lies outside the hall x {lo[0]}..{lo[0] + size[0]}"
                         f", y {lo[1]}..{lo[1] + size[1]}", path=path, row=hrow("start"),
                         field="start")
    seen: dict[str, int] = {}
    for i, obj in enumerate(layout.objects):
        row = rows[i] if rows else i + 1
        if not obj.name:
            raise InputError("empty object name", path=path, row=row, field="name")
        if obj.name in seen:
            raise InputError(f"duplicate object name '{obj.name}' (first in row {seen[obj.name]})",
                             path=path, row=row, field="name")
        seen[obj.name] = row
        for f, v in zip(POSE_FIELDS + SHIFT_COLUMNS, [getattr(obj, f) for f in POSE_FIELDS]
                        + list(obj.shift or ())):
            if not math.isfinite(v):
                raise InputError(f"{f} must be finite", path=path, row=row, field=f)
        if is_mesh_path(obj.template):  # a mesh file must lie in the layout's folder
            confined(resolve_mesh_path(obj.template, layout.base_dir), [layout.base_dir],
                     source=path, what=f"template {obj.template!r}", row=row, field="template")
        if not template_exists(obj.template, layout.base_dir):
            raise InputError(f"unknown template {obj.template!r}: neither a procedural template "
                             f"({', '.join(template_names())}) nor an existing mesh file",
                             path=path, row=row, field="template")
    return layout


def _number(text, path, row, field) -> float:
    try:
        value = float(text) if not isinstance(text, bool) else math.nan  # YAML true is no number
    except (TypeError, ValueError, OverflowError):  # OverflowError: an int beyond any float
        value = math.nan
    if not math.isfinite(value):
        raise InputError(f"expected a finite number, got {text!r}", path=path, row=row,
                         field=field)
    return value


def _bool(text, path, row, field) -> bool:
    if str(text).strip().lower() not in ("true", "false"):
        raise InputError(f"expected true or false, got {text!r}", path=path, row=row, field=field)
    return str(text).strip().lower() == "true"


def _parse(values: dict, hrows: dict, records: list, path: Path):
    """(layout, object rows, header rows) from raw header values {key: [text]} and object
    records [(line, {column: text, "shift": [text] | None})], shared by both file forms."""
    for key in REQUIRED_HEADER:
        if key not in values:
            raise InputError(f"missing header key '{key}'", path=path, field=key)
    h = {}
    for key, raw in values.items():
        if len(raw) != HEADER_SIZES[key]:
            raise InputError(f"'{key}' needs {HEADER_SIZES[key]} value(s), got {len(raw)}",
                             path=path, row=hrows.get(key), field=key)
        h[key] = tuple((_bool if key == "shell" else _number)(v, path, hrows.get(key), key)
                       for v in raw)
    objects = []
    for row, rec in records:
        pose = [_number(rec[f], path, row, f) for f in POSE_FIELDS]
        shift = rec.get("shift")
        if shift is not None:
            if not isinstance(shift, (list, tuple)) or len(shift) != 4:
                raise InputError("shift must be [dx, dy, dz, dyaw]", path=path, row=row,
                                 field="shift")
            shift = tuple(_number(v, path, row, c) for v, c in zip(shift, SHIFT_COLUMNS))
        objects.append(Placement(str(rec["name"]), *pose, str(rec["template"]), shift))
    layout = Layout(h["hall"], h["resolution"][0], h["start"], objects,
                    h.get("origin", (0.0, 0.0, 0.0)), h.get("shell", (True,))[0], path.parent)
    return layout, [row for row, _ in records], hrows


def _read_csv(text: str, path: Path):
    values, hrows, columns, records = {}, {}, None, []
    for lineno, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        if line.lstrip().startswith("#"):  # "# key: value" before the columns; else a comment
            key, sep, value = line.lstrip()[1:].partition(":")
            if sep and columns is None and key.strip().lower() in HEADER_SIZES:
                values[key.strip().lower()] = value.split()
                hrows[key.strip().lower()] = lineno
            continue
        cells = [c.strip() for c in next(csv.reader([line]))]
        if columns is None:
            if tuple(cells) not in (COLUMNS, COLUMNS + SHIFT_COLUMNS):
                raise InputError(f"expected the column row '{','.join(COLUMNS)}' (optionally "
                                 f"',{','.join(SHIFT_COLUMNS)}')", path=path, row=lineno)
            columns = cells
            continue
        if len(cells) != len(columns):
            raise InputError(f"expected {len(columns)} columns ({','.join(columns)}), got "
                             f"{len(cells)}", path=path, row=lineno)
        rec = dict(zip(columns, cells))
        shifted = any(rec.get(c) for c in SHIFT_COLUMNS)  # empty cells: not shifted
        rec["shift"] = [rec[c] for c in SHIFT_COLUMNS] if shifted else None
        records.append((lineno, rec))
    if columns is None and all(k in values for k in REQUIRED_HEADER):
        raise InputError(f"missing the column row '{','.join(COLUMNS)}'", path=path)
    return _parse(values, hrows, records, path)


def _read_yaml(text: str, path: Path):
    try:
        data, root = yaml.safe_load(text), yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        raise InputError(f"not valid YAML: {' '.join(str(exc).split())}", path=path) from None
    if not isinstance(data, dict) or not isinstance(data.get("hall"), dict) or \
            not isinstance(data.get("objects", []), list):
        raise InputError("expected a mapping {hall: {...}, objects: [...]}", path=path)
    nodes = {k.value: v for k, v in root.value}  # the composed nodes know their lines
    key = {"size": "hall"}  # the hall's size is `size:` under `hall:`
    values = {key.get(k, k): v if isinstance(v, list) else [v] for k, v in data["hall"].items()
              if key.get(k, k) in HEADER_SIZES}
    hrows = {key.get(k.value, k.value): v.start_mark.line + 1 for k, v in nodes["hall"].value}
    items = data.get("objects") or []
    rows = [n.start_mark.line + 1 for n in nodes["objects"].value] if items else []
    for item, row in zip(items, rows):
        if not isinstance(item, dict) or not set(COLUMNS) <= set(item) <= {*COLUMNS, "shift"}:
            raise InputError(f"an object needs the keys {', '.join(COLUMNS)} and optionally "
                             f"shift, got {item!r}", path=path, row=row)
    return _parse(values, hrows, list(zip(rows, items)), path)


def _fmt(v: float) -> str:
    return repr(float(v))  # shortest text that reads back to the same float


def _comment_lines(comment: str | None) -> str:
    """`comment` as `# ` lines; none may read as a header key (the reader would take it)."""
    lines = [] if comment is None else comment.splitlines()
    for line in lines:
        key, sep, _ = line.partition(":")
        if sep and key.strip().lower() in HEADER_SIZES:
            raise ValueError(f"a layout comment line must not start with a header key: {line!r}")
    return "".join(f"# {line}".rstrip() + "\n" for line in lines)


def _write_csv(layout: Layout, comment: str | None = None) -> str:
    out = io.StringIO()
    out.write(_comment_lines(comment))
    out.write(f"# hall: {' '.join(map(_fmt, layout.hall_size))}\n"
              f"# origin: {' '.join(map(_fmt, layout.origin))}\n"
              f"# resolution: {_fmt(layout.resolution)}\n"
              f"# start: {' '.join(map(_fmt, layout.start))}\n"
              f"# shell: {'true' if layout.shell else 'false'}\n")
    shifted = any(o.shift is not None for o in layout.objects)
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(COLUMNS + (SHIFT_COLUMNS if shifted else ()))
    for o in layout.objects:
        row = [o.name] + [_fmt(getattr(o, f)) for f in POSE_FIELDS] + [o.template]
        if shifted:
            row += [_fmt(v) for v in o.shift] if o.shift is not None else [""] * 4
        writer.writerow(row)
    return out.getvalue()


def _write_yaml(layout: Layout, comment: str | None = None) -> str:
    def floats(seq):
        return [float(v) for v in seq]

    hall = {"size": floats(layout.hall_size), "origin": floats(layout.origin),
            "resolution": float(layout.resolution), "start": floats(layout.start),
            "shell": bool(layout.shell)}
    objects = []
    for o in layout.objects:
        row = _Row(name=o.name, **{f: float(getattr(o, f)) for f in POSE_FIELDS},
                   template=o.template)
        if o.shift is not None:
            row["shift"] = floats(o.shift)
        objects.append(row)
    return _comment_lines(comment) + yaml.dump(
        {"hall": hall, "objects": objects}, Dumper=_Dumper, sort_keys=False,
        default_flow_style=None, width=4096)


class _Row(dict):
    """An object of the YAML form: written on one line, like a CSV row."""


class _Dumper(yaml.SafeDumper):
    pass


_Dumper.add_representer(_Row, lambda d, row: d.represent_mapping(
    "tag:yaml.org,2002:map", row.items(), flow_style=True))


def _suffix(path: Path) -> str:
    if path.suffix.lower() not in SUFFIXES:
        raise InputError(f"unknown layout file type '{path.suffix}' (expected "
                         f"{', '.join(SUFFIXES)})", path=path)
    return path.suffix.lower()


def load_layout(path: str | os.PathLike) -> Layout:
    """Reads and validates a layout file (.csv, .yaml or .yml); template mesh paths in it are
    relative to the file's folder and must lie inside it (see ess.world.paths)."""
    path = Path(path)
    reader = _read_csv if _suffix(path) == ".csv" else _read_yaml
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read layout file: {exc}", path=path) from None
    layout, rows, header_rows = reader(text, path)
    return validate(layout, path, rows, header_rows)


def save_layout(layout: Layout, path: str | os.PathLike, comment: str | None = None) -> None:
    """Writes the layout as CSV or YAML (by extension) to a temporary file, then renames it;
    `comment` (lines of text) goes first as `# ` lines, which the readers skip."""
    path = Path(path)
    write = _write_csv if _suffix(path) == ".csv" else _write_yaml
    text = write(layout, comment)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
