"""PointCloud2 <-> numpy on real ROS 2 messages: rclpy's, and rosbags' CDR twins of them."""

import array

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("sensor_msgs.msg")

from ess.errors import InputError  # noqa: E402
from ess.ros.pointcloud2 import pack_xyz, read_xyz, ros_cloud, stamp_msg, stamp_ns  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402
from sensor_msgs.msg import PointCloud2, PointField  # noqa: E402

# rclpy's type support imports lark-parser, which imports the deprecated sre_parse.
pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")
TYPESTORE = get_typestore(Stores.ROS2_KILTED)
DATATYPE = {"i1": 1, "u1": 2, "i2": 3, "u2": 4, "i4": 5, "u4": 6, "f4": 7, "f8": 8}


def cloud(records: np.ndarray, height: int = 1, row_step: int | None = None,
          pad_byte: int = 0xAB) -> PointCloud2:
    """An rclpy PointCloud2 holding a structured array's records, rows padded to row_step."""
    dtype = records.dtype
    width = len(records) // height
    row_step = row_step or width * dtype.itemsize
    rows = np.full((height, row_step), pad_byte, np.uint8)
    rows[:, : width * dtype.itemsize] = records.view(np.uint8).reshape(height, -1)
    msg = PointCloud2(height=height, width=width, point_step=dtype.itemsize, row_step=row_step,
                      is_bigendian=dtype[dtype.names[0]].byteorder == ">")
    msg.fields = [PointField(name=n, offset=dtype.fields[n][1], count=1,
                             datatype=DATATYPE[dtype.fields[n][0].str[1:]])
                  for n in dtype.names]
    msg.data = array.array("B", rows.tobytes())
    return msg


def records(points: np.ndarray, formats: dict, offsets: dict, itemsize: int) -> np.ndarray:
    """points (N, 3) as records of the given per-field formats and offsets (others zero)."""
    names = list(formats)
    dtype = np.dtype({"names": names, "formats": [formats[n] for n in names],
                      "offsets": [offsets[n] for n in names], "itemsize": itemsize})
    out = np.zeros(len(points), dtype)
    for i, axis in enumerate("xyz"):
        out[axis] = points[:, i]
    for n in names:
        if n not in ("x", "y", "z"):
            out[n] = 7  # some value in every extra field
    return out


def read_both(msg) -> np.ndarray:
    """read_xyz of the rclpy message, checked identical to its CDR-deserialized rosbags twin."""
    twin = TYPESTORE.deserialize_cdr(serialize_message(msg), "sensor_msgs/msg/PointCloud2")
    ours, theirs = read_xyz(msg), read_xyz(twin)
    assert ours.dtype == np.float64 and ours.shape == (msg.height * msg.width, 3)
    np.testing.assert_array_equal(ours, theirs)
    return ours


@pytest.fixture
def points():
    return np.random.default_rng(3).uniform(-40, 40, (50, 3))


def test_padded_point_step(points):
    recs = records(points, {"x": "<f4", "y": "<f4", "z": "<f4", "intensity": "<f4",
                            "ring": "<u2", "t": "<f8"},
                   {"x": 0, "y": 4, "z": 8, "intensity": 16, "ring": 20, "t": 24}, 32)
    np.testing.assert_allclose(read_both(cloud(recs)), points, rtol=1e-6, atol=1e-5)


def test_reordered_fields(points):
    recs = records(points, {"z": "<f4", "intensity": "<f4", "x": "<f4", "y": "<f4"},
                   {"z": 0, "intensity": 4, "x": 8, "y": 12}, 16)
    msg = cloud(recs)
    msg.fields = list(reversed(msg.fields))  # list order is irrelevant too
    np.testing.assert_allclose(read_both(msg), points, rtol=1e-6, atol=1e-5)


def test_float64_fields(points):
    recs = records(points, {"x": "<f8", "y": "<f8", "z": "<f8"}, {"x": 0, "y": 8, "z": 16}, 24)
    np.testing.assert_array_equal(read_both(cloud(recs)), points)


def test_big_endian(points):
    recs = records(points, {"x": ">f4", "y": ">f4", "z": ">f4"}, {"x": 0, "y": 4, "z": 8}, 12)
    msg = cloud(recs)
    assert msg.is_bigendian
    np.testing.assert_allclose(read_both(msg), points, rtol=1e-6, atol=1e-5)


def test_organised_nan_rows_and_row_padding():
    pts = np.arange(60, dtype=np.float64).reshape(20, 3) / 4
    pts[5:10] = np.nan  # row 1: no returns
    pts[15:20, 1] = np.inf
    recs = records(pts, {"x": "<f4", "y": "<f4", "z": "<f4"}, {"x": 0, "y": 4, "z": 8}, 16)
    msg = cloud(recs, height=4, row_step=5 * 16 + 12)  # 12 bytes of 0xAB after each row
    out = read_both(msg)
    np.testing.assert_array_equal(out, pts)  # row-major, NaN and Inf kept where they were


def test_int16_fields():
    pts = np.array([[-32768, 0, 32767], [1, -2, 3], [1200, -450, 17]], np.float64)
    recs = records(pts, {"x": "<i2", "y": "<i2", "z": "<i2", "ring": "<u1"},
                   {"x": 0, "y": 2, "z": 4, "ring": 6}, 8)
    np.testing.assert_array_equal(read_both(cloud(recs)), pts)


def test_ouster_round_trip_organised():
    rng = np.random.default_rng(5)
    pts = rng.uniform(-50, 50, (128 * 64, 3))
    pts[rng.random(len(pts)) < 0.1] = np.nan
    msg = ros_cloud(pts, "os_sensor", 1_700_000_000_123_456_789, layout="ouster", height=128)
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (128, 64, 48, 64 * 48)
    assert not msg.is_dense and msg.header.frame_id == "os_sensor"
    assert stamp_ns(msg.header) == 1_700_000_000_123_456_789
    out = read_both(msg)
    np.testing.assert_allclose(out, pts.astype(np.float32), rtol=0, atol=0)
    fields, step, data = pack_xyz(pts, layout="ouster", height=128)
    assert step == 48 and bytes(msg.data) == data
    assert [f.name for f in msg.fields] == [f[0] for f in fields]
    rec = np.frombuffer(data, np.dtype({"names": ["ring", "range"], "formats": ["<u2", "<u4"],
                                        "offsets": [26, 32], "itemsize": 48}))
    np.testing.assert_array_equal(rec["ring"], np.repeat(np.arange(128), 64))
    finite = np.isfinite(pts).all(axis=1)
    mm = np.rint(np.linalg.norm(pts[finite], axis=1) * 1000)
    np.testing.assert_array_equal(rec["range"][finite], mm)
    assert not rec["range"][~finite].any()


def test_xyz_layout_unorganised(points):
    fields, step, data = pack_xyz(points)
    assert fields == [("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 8, 7, 1)] and step == 16
    assert len(data) == 16 * len(points)
    msg = ros_cloud(points, "map", 5)
    assert (msg.height, msg.width, msg.row_step) == (1, len(points), 16 * len(points))
    assert msg.is_dense
    np.testing.assert_allclose(read_both(msg), points, rtol=1e-6, atol=1e-5)


def test_empty_cloud():
    assert read_both(ros_cloud(np.empty((0, 3)), "map", 0)).shape == (0, 3)
    assert read_xyz(PointCloud2()).shape == (0, 3)  # no fields at all: still empty


def xyz_cloud():
    pts = np.ones((4, 3))
    return cloud(records(pts, {"x": "<f4", "intensity": "<f4", "y": "<f4", "z": "<f4"},
                         {"x": 0, "intensity": 4, "y": 8, "z": 12}, 16))


def test_missing_field():
    msg = xyz_cloud()
    msg.fields = [f for f in msg.fields if f.name != "z"]
    with pytest.raises(InputError, match="no field 'z'") as err:
        read_xyz(msg, source="/ouster/points")
    assert err.value.field == "z" and err.value.path == "/ouster/points"
    assert "'x', 'intensity', 'y'" in str(err.value)


def test_truncated_data():
    msg = xyz_cloud()
    msg.data = msg.data[:60]
    with pytest.raises(InputError, match="60 bytes.*64 bytes") as err:
        read_xyz(msg)
    assert err.value.field == "data"


def _break(attribute, value, field="y"):
    def apply(msg):
        if attribute in ("datatype", "count", "offset"):
            setattr(next(f for f in msg.fields if f.name == field), attribute, value)
        else:
            setattr(msg, attribute, value)
    return apply


@pytest.mark.parametrize("breaking, field, words", [
    (_break("datatype", 9), "y", "unknown PointField datatype 9"),
    (_break("count", 3), "y", "count is 3"),
    (_break("offset", 13), "y", "offset 13 do not fit in point_step 16"),
    (_break("point_step", 14), "z", "offset 12 do not fit in point_step 14"),
    (_break("row_step", 60), "row_step", "row_step 60 is less than point_step 16 x width 4"),
])
def test_bad_layouts(breaking, field, words):
    msg = xyz_cloud()
    breaking(msg)
    with pytest.raises(InputError, match=words) as err:
        read_xyz(msg)
    assert err.value.field == field


def test_bad_pack_input():
    with pytest.raises(InputError, match="shape"):
        pack_xyz(np.zeros((4, 2)))
    with pytest.raises(InputError, match="unknown layout"):
        pack_xyz(np.zeros((4, 3)), layout="velodyne")
    with pytest.raises(InputError, match="5 points do not make 2 whole rows"):
        ros_cloud(np.zeros((5, 3)), "map", 0, height=2)


@pytest.mark.parametrize("ns", [0, 1_700_000_000_999_999_999, -1, 2**31 * 10**9 - 1])
def test_stamp_round_trip(ns):
    t = stamp_msg(ns)
    assert 0 <= t.nanosec < 10**9 and stamp_ns(t) == ns
    twin = TYPESTORE.deserialize_cdr(serialize_message(t), "builtin_interfaces/msg/Time")
    assert stamp_ns(twin) == ns
    header = TYPESTORE.types["std_msgs/msg/Header"](stamp=twin, frame_id="map")
    assert stamp_ns(header) == ns


def test_stamp_rejects_floats_and_overflow():
    with pytest.raises(InputError, match="integer nanoseconds"):
        stamp_msg(1.5e18)
    with pytest.raises(InputError, match="int32 seconds"):
        stamp_msg(2**31 * 10**9)
