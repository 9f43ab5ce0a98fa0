"""Property-based tests of PointCloud2 conversion (ess.ros.pointcloud2.read_xyz): real ROS 2
messages (rclpy's, and their CDR-deserialized rosbags twins) with corrupted layouts give
(height*width, 3) points or one clean InputError naming the source and the field."""

from __future__ import annotations

import array

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("sensor_msgs.msg")
# rclpy's type support imports lark-parser, which imports the deprecated sre_parse.
pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")

from ess.errors import InputError  # noqa: E402
from ess.ros.pointcloud2 import DATATYPES, pack_xyz, read_xyz  # noqa: E402
from fuzzing import check_input_error, corrupt_bytes, fuzz_settings  # noqa: E402
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402
from sensor_msgs.msg import PointCloud2, PointField  # noqa: E402

TYPESTORE = get_typestore(Stores.ROS2_KILTED)
SOURCE = "/ouster/points"
UINT32 = 2**32 - 1
near = st.integers(-3, 3)  # off-by-a-few: the usual mistake of a hand-made layout


@st.composite
def layouts(draw) -> dict:
    """A valid cloud (ESS's two layouts, or x/y/z of any datatype in any order with padding
    and an organised height) as PointCloud2 attributes."""
    n = draw(st.integers(0, 24))
    pts = np.random.default_rng(draw(st.integers(0, 2**16))).uniform(-50, 50, (n, 3))
    kind = draw(st.sampled_from(["xyz", "ouster", "any"]))
    if kind != "any":
        fields, point_step, data = pack_xyz(pts, kind)
        fields = [dict(name=f[0], offset=f[1], datatype=f[2], count=f[3]) for f in fields]
        height, endian = 1, False
    else:
        codes = [draw(st.sampled_from(sorted(DATATYPES))) for _ in "xyz"]
        sizes = [np.dtype(DATATYPES[c]).itemsize for c in codes]
        order = draw(st.permutations([0, 1, 2]))
        offsets, at = [0, 0, 0], 0
        for i in order:
            offsets[i], at = at, at + sizes[i] + draw(st.integers(0, 3))
        point_step = at + draw(st.integers(0, 8))
        endian = draw(st.booleans())
        dtype = np.dtype({"names": list("xyz"),
                          "formats": [(">" if endian else "<") + DATATYPES[c] for c in codes],
                          "offsets": offsets, "itemsize": point_step})
        rec = np.zeros(n, dtype)
        for i, axis in enumerate("xyz"):
            rec[axis] = pts[:, i].astype(dtype[axis])
        data = rec.tobytes()
        fields = [dict(name=a, offset=o, datatype=c, count=1)
                  for a, o, c in zip("xyz", offsets, codes)]
        height = draw(st.sampled_from([h for h in (1, 2, 3, 4) if n % h == 0]))
    width = n // height
    return dict(height=height, width=width, fields=fields, is_bigendian=endian,
                point_step=point_step, row_step=point_step * width, data=data)


@st.composite
def corrupt_layout(draw) -> dict:
    """A valid layout with zero to three of: a size attribute off by a few or anything, a
    field moved, retyped, renamed, recounted, dropped or repeated, the data damaged, the
    byte order flipped."""
    cloud = draw(layouts())
    for _ in range(draw(st.integers(0, 3))):
        kind = draw(st.sampled_from(["size", "size", "field", "field", "data", "endian"]))
        if kind == "size":
            name = draw(st.sampled_from(["height", "width", "point_step", "row_step"]))
            value = draw(st.one_of(near.map(lambda d, v=cloud[name]: v + d),
                                   st.integers(0, UINT32), st.just(0)))
            cloud[name] = min(max(value, 0), UINT32)
        elif kind == "field" and cloud["fields"]:
            fields = cloud["fields"]
            i = draw(st.integers(0, len(fields) - 1))
            what = draw(st.sampled_from(["offset", "datatype", "count", "name", "drop", "repeat"]))
            if what == "offset":
                fields[i]["offset"] = draw(st.one_of(
                    near.map(lambda d, v=fields[i]["offset"]: max(v + d, 0)),
                    st.integers(0, UINT32)))
            elif what == "datatype":
                fields[i]["datatype"] = draw(st.integers(0, 255))
            elif what == "count":
                fields[i]["count"] = draw(st.integers(0, UINT32))
            elif what == "name":
                fields[i]["name"] = draw(st.sampled_from(["X", "", "x ", "y", "z", "rgb", "é"]))
            elif what == "drop":
                del fields[i]
            else:
                fields.append(dict(fields[i], offset=draw(st.integers(0, 64))))
        elif kind == "data":
            cloud["data"] = draw(st.one_of(corrupt_bytes(cloud["data"]),
                                           st.binary(max_size=64)))
        else:
            cloud["is_bigendian"] = not cloud["is_bigendian"]
    return cloud


def message(cloud: dict) -> PointCloud2:
    msg = PointCloud2(height=cloud["height"], width=cloud["width"],
                      is_bigendian=cloud["is_bigendian"], point_step=cloud["point_step"],
                      row_step=cloud["row_step"], is_dense=False)
    msg.header.frame_id = "os_sensor"
    msg.fields = [PointField(**f) for f in cloud["fields"]]
    msg.data = array.array("B", cloud["data"])
    return msg


def read(msg) -> np.ndarray | None:
    try:
        points = read_xyz(msg, SOURCE)
    except Exception as err:  # noqa: BLE001 - the property is about every exception
        check_input_error(err, SOURCE)
        assert isinstance(err, InputError) and err.field, str(err)
        return None
    assert points.dtype == np.float64 and points.shape == (msg.height * msg.width, 3)
    return points


@fuzz_settings(300)
@given(cloud=corrupt_layout())
def test_corrupt_layouts(cloud):
    """rclpy's message and its rosbags twin: the same points or both refused."""
    msg = message(cloud)
    twin = TYPESTORE.deserialize_cdr(serialize_message(msg), "sensor_msgs/msg/PointCloud2")
    ours, theirs = read(msg), read(twin)
    assert (ours is None) == (theirs is None)
    if ours is not None:
        np.testing.assert_array_equal(ours, theirs)


@fuzz_settings(100)
@given(cloud=layouts())
def test_valid_layouts_read_back(cloud):
    """The uncorrupted layouts are read, organised clouds row by row."""
    points = read(message(cloud))
    assert points is not None
