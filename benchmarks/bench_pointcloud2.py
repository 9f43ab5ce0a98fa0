"""PointCloud2 -> numpy for an Ouster OS0-128 cloud: read_xyz against a per-point reader.

One 128 x 1024 cloud in ouster_ros' default point layout (48 bytes a point, 6 MB), ranges
0.5-50 m and about 10 % no-returns (half NaN, half zero as the driver sends them), built as
an rclpy message. Timed: read_xyz on that message and on its rosbags CDR deserialization,
ros_cloud building it, and a reference reader in the manner of sensor_msgs_py's read_points
(struct.iter_unpack point by point); medians, compared with a 10 Hz LiDAR's 100 ms budget.

    python benchmarks/bench_pointcloud2.py [--repeats N] [--json PATH]
"""

from __future__ import annotations

import argparse
import struct
import sys
import time
from pathlib import Path

import numpy as np
from common import write_json
from ess.ros.pointcloud2 import DATATYPES, read_xyz, ros_cloud

ROWS, COLUMNS = 128, 1024
BUDGET_S = 0.1  # a 10 Hz LiDAR: one cloud per 100 ms
STRUCT_CODES = {"i1": "b", "u1": "B", "i2": "h", "u2": "H", "i4": "i", "u4": "I", "f4": "f",
                "f8": "d"}


def os0_cloud(rng: np.random.Generator) -> np.ndarray:
    """(ROWS*COLUMNS, 3) points row by row: 90° vertical field of view, 360° per row."""
    elevation = np.radians(np.linspace(45, -45, ROWS))[:, None]
    azimuth = np.linspace(0, 2 * np.pi, COLUMNS, endpoint=False)[None, :]
    r = rng.uniform(0.5, 50.0, (ROWS, COLUMNS))
    pts = np.stack([r * np.cos(elevation) * np.cos(azimuth),
                    r * np.cos(elevation) * np.sin(azimuth),
                    r * np.sin(elevation) * np.ones_like(azimuth)], axis=-1).reshape(-1, 3)
    lost = rng.random(len(pts))
    pts[lost < 0.05] = np.nan
    pts[(lost >= 0.05) & (lost < 0.10)] = 0.0
    return pts


def reference_read(msg) -> np.ndarray:
    """x, y, z point by point with struct.iter_unpack, as sensor_msgs_py's read_points did."""
    fields = sorted((f for f in msg.fields if f.name in ("x", "y", "z")), key=lambda f: f.offset)
    fmt, at = ">" if msg.is_bigendian else "<", 0
    for f in fields:
        fmt += "x" * (f.offset - at) + STRUCT_CODES[DATATYPES[f.datatype]]
        at = f.offset + struct.calcsize("<" + STRUCT_CODES[DATATYPES[f.datatype]])
    unpacker = struct.Struct(fmt + "x" * (msg.point_step - at))
    data, row_bytes = memoryview(msg.data).cast("B"), msg.width * msg.point_step
    points = []
    for row in range(msg.height):
        start = row * msg.row_step
        points.extend(unpacker.iter_unpack(data[start:start + row_bytes]))
    order = [[f.name for f in fields].index(axis) for axis in ("x", "y", "z")]
    return np.array(points, np.float64).reshape(-1, 3)[:, order]


def median_s(fn, repeats: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50, help="of each fast case (>= 30)")
    parser.add_argument("--reference-repeats", type=int, default=5)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    if args.repeats < 30:
        parser.error("--repeats must be >= 30")

    from rclpy.serialization import serialize_message
    from rosbags.typesys import Stores, get_typestore

    points = os0_cloud(np.random.default_rng(11))
    stamp = 1_700_000_000_000_000_000
    msg = ros_cloud(points, "os_sensor", stamp, layout="ouster", height=ROWS)
    raw = serialize_message(msg)
    typestore = get_typestore(Stores.ROS2_KILTED)
    deserialize_s, twin = median_s(
        lambda: typestore.deserialize_cdr(raw, "sensor_msgs/msg/PointCloud2"), 5)

    rclpy_s, ours = median_s(lambda: read_xyz(msg), args.repeats)
    rosbags_s, theirs = median_s(lambda: read_xyz(twin), args.repeats)
    build_s, _ = median_s(lambda: ros_cloud(points, "os_sensor", stamp, "ouster", ROWS),
                          args.repeats)
    reference_s, expected = median_s(lambda: reference_read(msg), args.reference_repeats)
    np.testing.assert_array_equal(ours, expected)
    np.testing.assert_array_equal(theirs, expected)

    results = {
        "points": len(points),
        "point_step": msg.point_step,
        "bytes": len(msg.data),
        "repeats": args.repeats,
        "reference_repeats": args.reference_repeats,
        "rosbags_deserialize_ms": round(deserialize_s * 1e3, 3),
    }
    rows = (("read_xyz (rclpy msg)", "read_xyz_rclpy", rclpy_s, True),
            ("read_xyz (rosbags msg)", "read_xyz_rosbags", rosbags_s, True),
            ("ros_cloud (build)", "ros_cloud", build_s, False),
            ("reference iter_unpack", "reference", reference_s, True))
    print(f"{len(points):,} points x {msg.point_step} B ({len(msg.data) / 1e6:.1f} MB), "
          f"median of {args.repeats} ({args.reference_repeats} for the reference)")
    print(f"{'case':24s} {'median ms':>10s} {'of 100 ms':>10s} {'vs reference':>13s}")
    for label, key, seconds, comparable in rows:
        speedup = f"{reference_s / seconds:11.1f}x" if comparable else f"{'-':>12s}"
        print(f"{label:24s} {seconds * 1e3:10.2f} {seconds / BUDGET_S:9.1%} {speedup}")
        results[f"{key}_ms"] = round(seconds * 1e3, 3)
        results[f"{key}_budget_fraction"] = round(seconds / BUDGET_S, 4)
        if comparable and key != "reference":
            results[f"{key}_speedup_vs_reference"] = round(reference_s / seconds, 1)
    print(f"(rosbags deserialize_cdr of the cloud: {deserialize_s * 1e3:.2f} ms)")
    write_json(args.json, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
