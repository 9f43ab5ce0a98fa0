"""sensor_msgs/PointCloud2 <-> numpy, as pure functions (no rclpy at import).

`read_xyz` reads any object with PointCloud2's attributes: rclpy's message (data is an
array.array('B')) and rosbags' deserialized dataclass (data is a uint8 numpy array) alike, so
bag replay needs no ROS. It views the data buffer with strides, one column per coordinate,
and never loops over points in Python. `pack_xyz` writes the two layouts ESS publishes;
`ros_cloud` wraps them in an rclpy message (importing sensor_msgs only when called).
"""

from __future__ import annotations

import array
import operator

import numpy as np

from ess.errors import InputError

# sensor_msgs/PointField datatypes -> numpy type codes (byte order added per message).
DATATYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
INT8, UINT8, INT16, UINT16, INT32, UINT32, FLOAT32, FLOAT64 = range(1, 9)

# (name, offset, datatype, count) per layout, and the point step.
# "xyz": PCL's PointXYZ (x, y, z and a fourth float of SSE padding).
# "ouster": ouster_ros::Point, the driver's default ("original") point type, as registered
# in ouster-ros/include/ouster_ros/os_point.h: PCL_ADD_POINT4D, then intensity, t,
# reflectivity, ring, ambient, range; EIGEN_ALIGN16 rounds its 36 bytes up to 48.
LAYOUTS = {
    "xyz": ([("x", 0, FLOAT32, 1), ("y", 4, FLOAT32, 1), ("z", 8, FLOAT32, 1)], 16),
    "ouster": (
        [("x", 0, FLOAT32, 1), ("y", 4, FLOAT32, 1), ("z", 8, FLOAT32, 1),
         ("intensity", 16, FLOAT32, 1), ("t", 20, UINT32, 1),
         ("reflectivity", 24, UINT16, 1), ("ring", 26, UINT16, 1),
         ("ambient", 28, UINT16, 1), ("range", 32, UINT32, 1)],
        48,
    ),
}


def _buffer(data) -> np.ndarray:
    """The message's bytes as a flat uint8 array, without a copy where the type allows."""
    if isinstance(data, np.ndarray):
        return data.reshape(-1).view(np.uint8)
    try:
        return np.frombuffer(data, np.uint8)  # bytes, bytearray, array.array('B')
    except TypeError:  # a plain list of ints
        return np.asarray(data, np.uint8)


def _xyz_columns(msg, source: str) -> list[tuple[str, int, np.dtype]]:
    """(name, offset, dtype) of x, y and z, checked against the fields and the point step."""
    fields = {}
    for f in msg.fields:
        fields.setdefault(f.name, f)  # a repeated name: the first one counts
    order = ">" if msg.is_bigendian else "<"
    point_step = int(msg.point_step)
    columns = []
    for name in "xyz":
        f = fields.get(name)
        if f is None:
            present = ", ".join(repr(n) for n in fields) or "none"
            raise InputError(f"PointCloud2 has no field '{name}' (fields present: {present})",
                             path=source, field=name)
        code = DATATYPES.get(int(f.datatype))
        if code is None:
            raise InputError(f"unknown PointField datatype {f.datatype} (expected 1..8)",
                             path=source, field=name)
        if int(f.count) != 1:
            raise InputError(f"count is {f.count}, expected 1 for a coordinate",
                             path=source, field=name)
        dtype = np.dtype(order + code)
        if int(f.offset) < 0 or int(f.offset) + dtype.itemsize > point_step:
            raise InputError(f"{dtype.itemsize} bytes at offset {f.offset} do not fit in "
                             f"point_step {point_step}", path=source, field=name)
        columns.append((name, int(f.offset), dtype))
    return columns


def read_xyz(msg, source: str = "PointCloud2") -> np.ndarray:
    """(height*width, 3) float64 points of a PointCloud2, organised clouds row by row.

    Any field order, PointField datatype, byte order, point and row padding. NaN and Inf are
    kept (the caller drops them). An empty cloud (height or width 0) gives a (0, 3) array
    without its fields being looked at. Bad layouts raise InputError naming `source` and the
    field or attribute at fault.
    """
    height, width = int(msg.height), int(msg.width)
    if height == 0 or width == 0:
        return np.empty((0, 3), np.float64)
    columns = _xyz_columns(msg, source)
    point_step, row_step = int(msg.point_step), int(msg.row_step)
    if point_step * width > row_step:
        raise InputError(f"row_step {row_step} is less than point_step {point_step} x "
                         f"width {width}", path=source, field="row_step")
    buf = _buffer(msg.data)
    if len(buf) < row_step * height:
        raise InputError(f"data is truncated: {len(buf)} bytes, expected row_step {row_step} "
                         f"x height {height} = {row_step * height} bytes",
                         path=source, field="data")
    out = np.empty((height, width, 3), np.float64)
    for i, (_, offset, dtype) in enumerate(columns):
        # A strided view of one coordinate over every point; numpy handles misalignment.
        view = np.ndarray((height, width), dtype, buf, offset, (row_step, point_step))
        out[:, :, i] = view
    return out.reshape(-1, 3)


def _points(points) -> np.ndarray:
    pts = np.asarray(points, np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must have shape (N, 3), got {pts.shape}",
                         path="points", field="shape")
    return pts


def _layout(layout: str):
    if layout not in LAYOUTS:
        raise InputError(f"unknown layout {layout!r} (expected one of {sorted(LAYOUTS)})",
                         path="pack_xyz", field="layout")
    return LAYOUTS[layout]


def _width(n: int, height: int | None) -> int:
    if height is None:
        return n
    if height <= 0 or n % height:
        raise InputError(f"{n} points do not make {height} whole rows",
                         path="points", field="height")
    return n // height


def _pack_array(pts: np.ndarray, layout: str, height: int | None) -> np.ndarray:
    """The packed points as a structured array (ros_cloud copies it without a bytes step)."""
    fields, point_step = _layout(layout)
    names = [f[0] for f in fields] + ["_w"]
    dtype = np.dtype({"names": names,
                      "formats": ["<" + DATATYPES[f[2]] for f in fields] + ["<f4"],
                      "offsets": [f[1] for f in fields] + [12],
                      "itemsize": point_step})
    packed = np.zeros(len(pts), dtype)
    packed["x"], packed["y"], packed["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    packed["_w"] = 1.0  # PCL_ADD_POINT4D's fourth float, as pcl::toROSMsg copies it
    if layout == "ouster":
        width = _width(len(pts), height)
        if height is not None:
            packed["ring"] = np.repeat(np.arange(height, dtype=np.uint16), width)
        # Range in millimetres; the driver's no-return points (NaN here) have range 0.
        mm = np.rint(np.linalg.norm(pts, axis=1) * 1000.0)
        packed["range"] = np.clip(np.nan_to_num(mm, nan=0.0, posinf=0.0), 0, 2**32 - 1)
    return packed


def pack_xyz(points, layout: str = "xyz", height: int | None = None):
    """(fields, point_step, data bytes) of (N, 3) points in a layout, little-endian.

    fields is a list of (name, offset, datatype, count). "xyz": three float32 at 0/4/8,
    point_step 16 (the padding float at 12 is 1.0, as PCL writes it). "ouster": ouster_ros'
    default point (point_step 48) with intensity, reflectivity, ambient and t 0, range the
    distance from the origin in mm (0 for a non-finite point), ring the row index when
    `height` is given (organised), else 0.
    """
    pts = _points(points)
    fields, point_step = _layout(layout)
    return list(fields), point_step, _pack_array(pts, layout, height).tobytes()


def ros_cloud(points, frame_id: str, stamp_ns: int, layout: str = "xyz",
              height: int | None = None):
    """An rclpy sensor_msgs/PointCloud2 of (N, 3) points (see pack_xyz for the layouts).

    height None: unorganised (height 1, width N); else organised height x N/height, the
    points row by row. is_dense says whether every point is finite.
    """
    from sensor_msgs.msg import PointCloud2, PointField

    pts = _points(points)
    fields, point_step = _layout(layout)
    width = _width(len(pts), height)
    packed = _pack_array(pts, layout, height)
    msg = PointCloud2()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp_msg(stamp_ns)
    msg.height, msg.width = (1, len(pts)) if height is None else (height, width)
    msg.fields = [PointField(name=n, offset=o, datatype=d, count=c) for n, o, d, c in fields]
    msg.is_bigendian = False
    msg.point_step, msg.row_step = point_step, point_step * msg.width
    # An array.array('B') is the one fast type: rclpy stores or memcpy-copies it (≈1 ms for
    # 6 MB), while bytes go through a per-byte check when ROS_PYTHON_CHECK_FIELDS=1.
    data = array.array("B")
    data.frombytes(packed.view(np.uint8))
    msg.data = data
    msg.is_dense = bool(np.isfinite(pts).all())
    return msg


def stamp_ns(header) -> int:
    """Exact integer nanoseconds of a std_msgs/Header (its stamp) or a builtin_interfaces/Time."""
    stamp = getattr(header, "stamp", header)
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def stamp_msg(ns: int):
    """A builtin_interfaces/Time of integer nanoseconds (floor seconds, nanosec in [0, 1e9))."""
    from builtin_interfaces.msg import Time

    try:
        ns = operator.index(ns)  # no floats: they cannot hold today's stamps to the ns
    except TypeError:
        raise InputError(f"stamp must be integer nanoseconds, got {type(ns).__name__}",
                         path="stamp", field="ns") from None
    sec, nanosec = divmod(ns, 1_000_000_000)
    if not -(2**31) <= sec < 2**31:
        raise InputError(f"{ns} ns is outside builtin_interfaces/Time's int32 seconds",
                         path="stamp", field="sec")
    return Time(sec=sec, nanosec=nanosec)
