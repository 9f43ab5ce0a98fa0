"""Reference point cloud: uniform area-weighted surface samples with the id of their object.

Sampling is vectorised (no per-point Python) and done in chunks of faces so ~10^7 points
fit in memory as float32. Each face gets floor(area * density) points plus one more with
probability equal to the remainder: unbiased like a multinomial draw, but with far less
clumping, and the total stays within a fraction of a percent of area * density.

Points are stored as float32 (as OctoMap and PCL hold them). Rounding to float32 moves a point
by up to half an ulp, which moves points of a face lying exactly on a voxel boundary (common:
layouts use round numbers) into the neighbour voxel. Given the model's resolution, each point
is nudged by an ulp or two so that its voxel is the one the voxelizer gave its float64
original, and "every reference point lies in an occupied voxel" holds exactly.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ess.errors import InputError
from ess.fileio import atomic_path
from ess.keys import KEY_OFFSET, coord_to_key

# One row of the PLY body; the names are the PLY property names.
PLY_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("object_id", "<i4")])
# A mission's tls.ply (and the rows its tls.laz is written from): the same plus the
# 0-based index of the scan each point came from.
PLY_SCAN_DTYPE = np.dtype(PLY_DTYPE.descr + [("scan", "<i4")])
_CHUNK_POINTS = 2_000_000  # bounds the float64 temporaries to ~100 MB
# voxelize_triangles tests voxel boxes shifted down by 1e-9 voxel: a point that close below a
# voxel face belongs to the voxel above. So a sample's intended key is the voxelizer's, which
# deliberately differs from OctoMap's (ess.keys.coord_to_key) by that shift; its float32 copy
# is nudged until OctoMap's key of it is the intended one.
_VOXEL_EPS = 1e-9


def _voxelizer_key(p64: np.ndarray, resolution: float) -> np.ndarray:
    """The voxel the voxelizer gives a point on a face: coord_to_key's arithmetic, shifted."""
    return (np.floor(p64 * (1.0 / resolution) + _VOXEL_EPS) + KEY_OFFSET).astype(np.int64)


def _keep_voxels(p64: np.ndarray, p32: np.ndarray, resolution: float) -> None:
    """Nudges p32 (in place) by ulps until its OctoMap key is the voxelizer's key of p64."""
    want = _voxelizer_key(p64, resolution)
    for _ in range(8):  # |p32 - p64| <= 1/2 ulp, so one or two steps suffice
        have = coord_to_key(p32, resolution)
        bad = have != want
        if not bad.any():
            return
        toward = np.where(have[bad] < want[bad], np.inf, -np.inf).astype(np.float32)
        p32[bad] = np.nextafter(p32[bad], toward)


def face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area of each triangle."""
    tri = vertices[faces]
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def sample_surface(
    vertices: np.ndarray,
    faces: np.ndarray,
    density: float,
    rng: np.random.Generator,
    face_ids: np.ndarray | None = None,
    face_mask: np.ndarray | None = None,
    resolution: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Samples the triangles uniformly at `density` points/m².

    Returns (points (N,3) float32, ids (N,) int32) where ids[i] = face_ids[face of point i]
    (0 when face_ids is None). Faces with face_mask False are not sampled. With `resolution`,
    each float32 point stays in its float64 original's voxel (see the module doc).
    """
    if not density > 0:
        raise InputError(f"density must be > 0 points/m², got {density}", field="density")
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    face_ids = np.zeros(len(faces), np.int32) if face_ids is None else np.asarray(face_ids)
    if face_mask is not None:
        faces, face_ids = faces[face_mask], face_ids[face_mask]
    areas = face_areas(vertices, faces)
    expected = areas * density
    counts = np.floor(expected).astype(np.int64)
    counts += rng.random(len(counts)) < (expected - counts)
    total = int(counts.sum())
    points = np.empty((total, 3), np.float32)
    ids = np.empty(total, np.int32)
    # Chunk boundaries on faces so that each chunk holds about _CHUNK_POINTS points.
    ends = np.cumsum(counts)
    cuts = np.searchsorted(ends, np.arange(_CHUNK_POINTS, total, _CHUNK_POINTS), side="right")
    start_face, start_pt = 0, 0
    for end_face in [*cuts.tolist(), len(faces)]:
        c = counts[start_face:end_face]
        n = int(c.sum())
        if n:
            which = np.repeat(np.arange(start_face, end_face), c)
            tri = vertices[faces[which]]  # (n,3,3)
            r = rng.random((n, 2))
            # Reflect samples of the parallelogram's far half back into the triangle.
            flip = r.sum(axis=1) > 1.0
            r[flip] = 1.0 - r[flip]
            p = tri[:, 0] + r[:, :1] * (tri[:, 1] - tri[:, 0]) + r[:, 1:] * (tri[:, 2] - tri[:, 0])
            p32 = p.astype(np.float32)
            if resolution is not None:
                _keep_voxels(p, p32, resolution)
            points[start_pt : start_pt + n] = p32
            ids[start_pt : start_pt + n] = face_ids[which]
        start_face, start_pt = end_face, start_pt + n
    return points, ids


def write_ply(path: str | os.PathLike, points: np.ndarray, ids: np.ndarray) -> int:
    """Writes binary little-endian PLY (float x,y,z, int object_id) atomically; returns bytes."""
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] != 3 or len(ids) != len(points):
        raise ValueError(f"points must be (N,3) with N ids, got {points.shape} and {len(ids)}")
    body = np.empty(len(points), PLY_DTYPE)
    body["x"], body["y"], body["z"] = points[:, 0], points[:, 1], points[:, 2]
    body["object_id"] = ids
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        "comment ESS reference cloud; object_id >= 0 is the row of objects.csv, < 0 the shell\n"
        f"element vertex {len(points)}\n"
        "property float x\nproperty float y\nproperty float z\nproperty int object_id\n"
        "end_header\n"
    )
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(header.encode("ascii"))
            body.tofile(f)
    return len(header) + body.nbytes


def _read_header(f, path: Path) -> tuple[np.dtype, int, int]:
    """(row dtype, vertex count, header bytes) of a PLY written by ESS, f at its start."""
    header = b""
    while not header.endswith(b"end_header\n"):
        line = f.readline()
        if not line:
            raise InputError("not a PLY file (no end_header)", path=path)
        header += line
    lines = header.decode("ascii", errors="replace").splitlines()
    props = [ln.split()[2] for ln in lines if ln.startswith("property ")]
    dtype = {tuple(PLY_DTYPE.names): PLY_DTYPE,
             tuple(PLY_SCAN_DTYPE.names): PLY_SCAN_DTYPE}.get(tuple(props))
    if "format binary_little_endian 1.0" not in lines or dtype is None:
        raise InputError("expected a binary little-endian PLY with x,y,z,object_id[,scan]",
                         path=path)
    try:
        n = next(int(ln.split()[2]) for ln in lines if ln.startswith("element vertex"))
    except (StopIteration, ValueError, IndexError):
        raise InputError("PLY header has no vertex count", path=path) from None
    if n < 0:
        raise InputError(f"PLY header gives a negative vertex count ({n})", path=path)
    return dtype, n, len(header)


def _read_body(path: Path) -> np.ndarray:
    """The vertex rows of a PLY written by ESS (x,y,z,object_id[,scan]) as a structured array."""
    with open(path, "rb") as f:
        dtype, n, _ = _read_header(f, path)
        body = np.fromfile(f, dtype, count=n)
    if len(body) != n:
        raise InputError(f"truncated PLY: {len(body)} of {n} points", path=path)
    return body


def map_ply(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, int]:
    """The cloud of an ESS PLY memory-mapped, read-only: (points (N,3) float32, ids (N,)
    int32, header bytes). Both are strided views of the file's rows, no copy: pages are read
    when touched and shared with the page cache (a 10^8-point reference costs no 1.6 GB
    read up front). Values equal read_ply's."""
    path = Path(path)
    with open(path, "rb") as f:
        dtype, n, offset = _read_header(f, path)
    size = path.stat().st_size
    if size < offset + n * dtype.itemsize:
        raise InputError(f"truncated PLY: {(size - offset) // dtype.itemsize} of {n} points",
                         path=path)
    if n == 0:
        return np.zeros((0, 3), np.float32), np.zeros(0, np.int32), offset
    raw = np.memmap(path, np.uint8, mode="r", offset=offset, shape=(n * dtype.itemsize,))
    row = dtype.itemsize
    points = np.ndarray((n, 3), "<f4", buffer=raw, offset=dtype.fields["x"][1],
                        strides=(row, 4))
    ids = np.ndarray((n,), "<i4", buffer=raw, offset=dtype.fields["object_id"][1],
                     strides=(row,))
    return points, ids, offset


def read_ply(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Reads a cloud written by write_ply or CloudWriter: (points (N,3) float32, ids (N,) int32)."""
    body = _read_body(Path(path))
    points = np.stack([body["x"], body["y"], body["z"]], axis=1)
    return points, body["object_id"].astype(np.int32)


def read_scans_ply(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(points, ids, scan index per point or None when the file has none) of an ESS PLY."""
    body = _read_body(Path(path))
    points = np.stack([body["x"], body["y"], body["z"]], axis=1)
    scan = body["scan"].astype(np.int32) if "scan" in body.dtype.names else None
    return points, body["object_id"].astype(np.int32), scan
