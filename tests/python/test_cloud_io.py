"""read_cloud on files written by the same libraries a surveyor's tools use (generated here)."""

import logging
import uuid

import laspy
import numpy as np
import plyfile
import pye57
import pypcd4
import pytest
from ess.errors import InputError
from ess.evaluation import cloud_io
from ess.evaluation.cloud_io import GatheredCloud, read_cloud
from ess.sim.clouds import NO_OBJECT, CloudWriter
from pye57 import libe57
from scipy.spatial.transform import Rotation


def local_points(rng, n):
    """Points a scanner might see, exactly representable in float32 (pye57 stores singles)."""
    return rng.uniform(-20, 20, (n, 3)).astype(np.float32).astype(np.float64)


def write_e57(path, scans):
    """scans: (local points, invalid state or None, quaternion w,x,y,z, translation)."""
    with pye57.E57(str(path), mode="w") as e57:
        for pts, invalid, quat, t in scans:
            data = {"cartesianX": pts[:, 0], "cartesianY": pts[:, 1], "cartesianZ": pts[:, 2]}
            if invalid is not None:
                data["cartesianInvalidState"] = invalid.astype(np.int8)
            e57.write_scan_raw(data, rotation=np.asarray(quat, float),
                               translation=np.asarray(t, float))


def write_spherical_e57(path, rae, invalid):
    """A spherical-only scan (as some scanners export), written with libE57 directly."""
    with pye57.E57(str(path), mode="w") as e57:
        imf = e57.image_file
        scan = libe57.StructureNode(imf)
        scan.set("guid", libe57.StringNode(imf, f"{{{uuid.uuid4()}}}"))
        proto = libe57.StructureNode(imf)
        for name in ("sphericalRange", "sphericalAzimuth", "sphericalElevation"):
            proto.set(name, libe57.FloatNode(imf, 0.0, libe57.E57_DOUBLE, -1e3, 1e3))
        proto.set("sphericalInvalidState", libe57.IntegerNode(imf, 0, 0, 2))
        points = libe57.CompressedVectorNode(imf, proto, libe57.VectorNode(imf, True))
        scan.set("points", points)
        e57.data3d.append(scan)
        arrays, buffers = e57.make_buffers(
            ["sphericalRange", "sphericalAzimuth", "sphericalElevation",
             "sphericalInvalidState"], len(rae))
        for i, name in enumerate(("sphericalRange", "sphericalAzimuth", "sphericalElevation")):
            arrays[name][:] = rae[:, i]
        arrays["sphericalInvalidState"][:] = invalid
        writer = points.writer(buffers)
        writer.write(len(rae))
        writer.close()


def quat_wxyz(rotation):
    x, y, z, w = rotation.as_quat()
    return [w, x, y, z]


@pytest.fixture
def two_scan_e57(tmp_path):
    rng = np.random.default_rng(1)
    rot0 = Rotation.from_euler("z", 30, degrees=True)
    rot1 = Rotation.from_euler("xyz", [5, -10, 140], degrees=True)
    p0, p1 = local_points(rng, 500), local_points(rng, 700)
    invalid1 = np.zeros(700, int)
    invalid1[[3, 50, 699]] = [2, 1, 2]  # no return, direction only, no return
    path = tmp_path / "Site.E57"  # upper case: the suffix is case-insensitive
    write_e57(path, [(p0, np.zeros(500, int), quat_wxyz(rot0), [10.0, -2.0, 0.5]),
                     (p1, invalid1, quat_wxyz(rot1), [-3.0, 40.0, 1.2])])
    want0 = rot0.apply(p0) + [10.0, -2.0, 0.5]
    want1 = rot1.apply(p1[invalid1 == 0]) + [-3.0, 40.0, 1.2]
    return path, np.vstack([want0, want1]), np.repeat([0, 1], [500, 697])


def test_e57_scans_come_out_in_the_common_frame(two_scan_e57):
    path, want, scans = two_scan_e57
    cloud = read_cloud(path)
    assert isinstance(cloud, GatheredCloud) and cloud.source == path
    assert cloud.points.dtype == np.float64 and cloud.points.shape == (1197, 3)
    np.testing.assert_allclose(cloud.points, want, rtol=0, atol=1e-6)
    assert cloud.scan.dtype == np.int32
    np.testing.assert_array_equal(cloud.scan, scans)
    assert cloud.object_id is None


def test_e57_read_in_many_chunks_gives_the_same_cloud(two_scan_e57, monkeypatch):
    path, want, scans = two_scan_e57
    monkeypatch.setattr(cloud_io.common, "CHUNK", 64)
    cloud = read_cloud(path)
    np.testing.assert_allclose(cloud.points, want, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(cloud.scan, scans)


def test_e57_without_pose_is_taken_as_is(tmp_path):
    pts = local_points(np.random.default_rng(2), 50)
    path = tmp_path / "a.e57"
    write_e57(path, [(pts, None, [1, 0, 0, 0], [0, 0, 0])])
    np.testing.assert_allclose(read_cloud(path).points, pts, atol=1e-6)


def test_e57_spherical_scan_is_converted(tmp_path):
    rng = np.random.default_rng(3)
    rae = np.column_stack([rng.uniform(1, 30, 200), rng.uniform(-np.pi, np.pi, 200),
                           rng.uniform(-1.2, 1.2, 200)])
    invalid = np.zeros(200, int)
    invalid[:5] = 2
    path = tmp_path / "sph.e57"
    write_spherical_e57(path, rae, invalid)
    cloud = read_cloud(path)
    r, az, el = rae[5:].T
    want = np.column_stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az),
                            r * np.sin(el)])
    np.testing.assert_allclose(cloud.points, want, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(cloud.points, axis=1), r, atol=1e-9)


def test_e57_all_invalid_is_an_empty_cloud(tmp_path):
    path = tmp_path / "dark.e57"  # no return anywhere (pye57's writer refuses such a scan)
    write_spherical_e57(path, np.ones((10, 3)), np.full(10, 2))
    with pytest.raises(InputError, match="dark.e57.*no valid points"):
        read_cloud(path)


def write_las(path, xyz, source_ids, scale=0.001, offset=(500000.0, 5400000.0, 100.0),
              point_format=3):
    header = laspy.LasHeader(point_format=point_format,
                             version="1.4" if point_format >= 6 else "1.2")
    header.scales = np.full(3, scale)
    header.offsets = np.asarray(offset)
    las = laspy.LasData(header)
    las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    las.point_source_id = source_ids
    las.write(str(path))


@pytest.mark.parametrize("suffix,point_format", [(".las", 3), (".laz", 3), (".LAZ", 6),
                                                 (".las", 6)])
def test_las_scaled_coordinates_and_source_ids_as_scans(tmp_path, suffix, point_format,
                                                        monkeypatch):
    monkeypatch.setattr(cloud_io.common, "CHUNK", 333)  # several chunks through chunk_iterator
    rng = np.random.default_rng(5)
    xyz = np.column_stack([500000 + rng.uniform(0, 80, 2000), 5400000 + rng.uniform(0, 40, 2000),
                           100 + rng.uniform(0, 12, 2000)])
    ids = rng.choice([3, 7, 12], 2000).astype(np.uint16)  # the exporter's scan numbers
    path = tmp_path / f"hall{suffix}"
    write_las(path, xyz, ids, point_format=point_format)
    if suffix != ".las":  # really compressed
        assert path.read_bytes()[:4] == b"LASF" and path.stat().st_size < 2000 * 28 / 1.5
    cloud = read_cloud(path)
    assert cloud.points.shape == (2000, 3)
    np.testing.assert_allclose(cloud.points, xyz, rtol=0, atol=0.0005 + 1e-9)  # half a unit
    np.testing.assert_array_equal(cloud.scan, np.searchsorted([3, 7, 12], ids))
    assert cloud.scan.dtype == np.int32 and cloud.object_id is None


def test_las_without_source_ids_has_no_scan(tmp_path):
    xyz = np.random.default_rng(6).uniform(0, 10, (100, 3))
    path = tmp_path / "a.las"
    write_las(path, xyz, np.zeros(100, np.uint16), offset=(0, 0, 0))
    cloud = read_cloud(path)
    assert cloud.scan is None
    np.testing.assert_allclose(cloud.points, xyz, atol=0.0005 + 1e-9)


def pcd_table(rng, n):
    xyz = rng.uniform(-5, 5, (n, 3)).astype(np.float32)
    return xyz, rng.integers(0, 4, n).astype(np.int32), rng.integers(-3, 40, n).astype(np.int32)


@pytest.mark.parametrize("encoding", ["ascii", "binary", "binary_compressed"])
def test_pcd_encodings(tmp_path, encoding):
    xyz, scan, obj = pcd_table(np.random.default_rng(7), 300)
    pcd = pypcd4.PointCloud.from_points([xyz[:, 0], xyz[:, 1], xyz[:, 2], scan, obj],
                                        ("x", "y", "z", "scan", "object_id"),
                                        (np.float32, np.float32, np.float32, np.int32,
                                         np.int32))
    path = tmp_path / "c.pcd"
    pcd.save(str(path), encoding=pypcd4.Encoding(encoding))
    assert f"DATA {encoding}".encode() in path.read_bytes()[:400]
    cloud = read_cloud(path)
    np.testing.assert_allclose(cloud.points, xyz, rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(cloud.scan, scan)
    np.testing.assert_array_equal(cloud.object_id, obj)


def test_pcd_xyz_only(tmp_path):
    xyz = np.random.default_rng(8).uniform(-5, 5, (50, 3)).astype(np.float32)
    path = tmp_path / "xyz.pcd"
    pypcd4.PointCloud.from_xyz_points(xyz).save(str(path))
    cloud = read_cloud(path)
    np.testing.assert_array_equal(cloud.points, xyz.astype(np.float64))
    assert cloud.scan is None and cloud.object_id is None


def write_ply(path, columns, text, element="vertex"):
    body = np.empty(len(columns["x"]), [(k, v.dtype) for k, v in columns.items()])
    for k, v in columns.items():
        body[k] = v
    plyfile.PlyData([plyfile.PlyElement.describe(body, element)], text=text).write(str(path))


@pytest.mark.parametrize("text", [True, False])
@pytest.mark.parametrize("extra", [(), ("scan", "object_id"), ("scan_index",)])
def test_ply_with_and_without_scan_and_object_id(tmp_path, text, extra):
    rng = np.random.default_rng(9)
    cols = {"x": rng.uniform(-9, 9, 400), "y": rng.uniform(-9, 9, 400),
            "z": rng.uniform(0, 4, 400).astype(np.float32)}  # mixed float widths
    for name in extra:
        cols[name] = rng.integers(0, 6, 400).astype(np.int32)
    path = tmp_path / "p.ply"
    write_ply(path, cols, text)
    cloud = read_cloud(path)
    want = np.column_stack([cols["x"], cols["y"], cols["z"].astype(np.float64)])
    np.testing.assert_allclose(cloud.points, want, rtol=0, atol=1e-12 if not text else 1e-6)
    scan_name = next((n for n in extra if n.startswith("scan")), None)
    if scan_name:
        np.testing.assert_array_equal(cloud.scan, cols[scan_name])
    else:
        assert cloud.scan is None
    if "object_id" in extra:
        np.testing.assert_array_equal(cloud.object_id, cols["object_id"])
    else:
        assert cloud.object_id is None


def test_ply_points_in_another_element(tmp_path):
    cols = {"x": np.arange(5.0), "y": np.zeros(5), "z": np.ones(5)}
    path = tmp_path / "points.ply"
    write_ply(path, cols, text=False, element="point")
    np.testing.assert_array_equal(read_cloud(path).points[:, 0], np.arange(5.0))


def test_ess_ply_writer_output(tmp_path):
    rng = np.random.default_rng(10)
    pts = rng.uniform(0, 16, (1000, 3))
    ids = rng.integers(-2, 5, 1000).astype(np.int32)
    writer = CloudWriter(tmp_path / "tls.ply")
    writer.append(pts[:600], ids[:600])
    writer.append(pts[600:])  # ids default to NO_OBJECT
    path = writer.close()
    cloud = read_cloud(path)
    np.testing.assert_allclose(cloud.points, pts.astype(np.float32), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(cloud.object_id[:600], ids[:600])
    assert (cloud.object_id[600:] == NO_OBJECT).all() and cloud.scan is None


def test_non_finite_points_are_dropped_and_counted(tmp_path, caplog):
    xyz = np.random.default_rng(11).uniform(0, 1, (100, 3))
    xyz[[4, 17, 99], [0, 2, 1]] = [np.nan, np.inf, -np.inf]
    obj = np.arange(100, dtype=np.int32)
    path = tmp_path / "holes.ply"
    write_ply(path, {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2], "object_id": obj},
              text=False)
    with caplog.at_level(logging.WARNING, logger=cloud_io.__name__):
        cloud = read_cloud(path)
    keep = np.ones(100, bool)
    keep[[4, 17, 99]] = False
    np.testing.assert_array_equal(cloud.points, xyz[keep])
    np.testing.assert_array_equal(cloud.object_id, obj[keep])  # attributes stay aligned
    assert any("dropped 3 points" in r.getMessage() and "holes.ply" in r.getMessage()
               for r in caplog.records)


def test_max_points_is_an_exact_reproducible_uniform_sample(tmp_path, monkeypatch):
    monkeypatch.setattr(cloud_io.common, "CHUNK", 700)  # the sample is spread over many chunks
    n = 20000
    x = np.arange(n, dtype=np.float64)
    path = tmp_path / "big.ply"
    write_ply(path, {"x": x, "y": np.zeros(n), "z": np.zeros(n),
                     "scan": (x // 1000).astype(np.int32)}, text=False)
    a, b = read_cloud(path, max_points=2000), read_cloud(path, max_points=2000)
    np.testing.assert_array_equal(a.points, b.points)
    picked = a.points[:, 0].astype(int)
    assert len(picked) == 2000 and len(np.unique(picked)) == 2000
    np.testing.assert_array_equal(a.scan, picked // 1000)  # attributes follow their points
    counts = np.bincount(picked // 2000, minlength=10)  # ~200 per tenth of the file
    assert counts.min() > 150 and counts.max() < 250
    assert len(read_cloud(path, max_points=n + 5)) == n


def test_max_points_on_e57_keeps_scans_and_poses(two_scan_e57):
    path, want, scans = two_scan_e57
    cloud = read_cloud(path, max_points=300)
    assert 290 <= len(cloud) <= 300  # the 3 invalid records may be among those drawn
    # every point drawn is one of the full cloud's, with its scan
    full = {tuple(np.round(p, 5)): s for p, s in zip(want, scans)}
    assert all(full[tuple(np.round(p, 5))] == s for p, s in zip(cloud.points, cloud.scan))


# ----------------------------------------------------------------------------- bad input

@pytest.fixture
def good_files(tmp_path, two_scan_e57):
    rng = np.random.default_rng(12)
    xyz = rng.uniform(0, 10, (3000, 3))
    files = {".e57": two_scan_e57[0]}
    for suffix in (".las", ".laz"):
        files[suffix] = tmp_path / f"g{suffix}"
        write_las(files[suffix], xyz, np.ones(3000, np.uint16), offset=(0, 0, 0))
    files[".pcd"] = tmp_path / "g.pcd"
    pypcd4.PointCloud.from_xyz_points(xyz.astype(np.float32)).save(
        str(files[".pcd"]), encoding=pypcd4.Encoding.BINARY)
    files[".ply"] = tmp_path / "g.ply"
    write_ply(files[".ply"], {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]}, text=False)
    return files


@pytest.mark.parametrize("suffix", [".e57", ".las", ".laz", ".pcd", ".ply"])
def test_truncated_file_is_an_input_error(good_files, tmp_path, suffix):
    data = good_files[suffix].read_bytes()
    path = tmp_path / f"cut{suffix}"
    path.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(InputError, match=f"cut\\{suffix}"):
        read_cloud(path)


@pytest.mark.parametrize("suffix", [".e57", ".las", ".laz", ".pcd", ".ply"])
def test_garbage_bytes_are_an_input_error(tmp_path, suffix):
    path = tmp_path / f"junk{suffix}"
    path.write_bytes(np.random.default_rng(13).integers(0, 256, 5000, np.uint8).tobytes())
    with pytest.raises(InputError, match=f"junk\\{suffix}"):
        read_cloud(path)


def test_missing_z_is_an_input_error(tmp_path):
    ply = tmp_path / "flat.ply"
    write_ply(ply, {"x": np.zeros(3), "y": np.zeros(3)}, text=True)
    with pytest.raises(InputError, match="flat.ply.*x, y, z"):
        read_cloud(ply)
    pcd = tmp_path / "flat.pcd"
    pypcd4.PointCloud.from_points([np.zeros(3), np.zeros(3)], ("x", "y"),
                                  (np.float32, np.float32)).save(str(pcd))
    with pytest.raises(InputError, match="flat.pcd.*no z field"):
        read_cloud(pcd)


def test_unknown_suffix_and_missing_file(tmp_path):
    (tmp_path / "scan.xyz").write_text("0 0 0\n")
    with pytest.raises(InputError, match="scan.xyz.*unknown point-cloud format '.xyz'"):
        read_cloud(tmp_path / "scan.xyz")
    with pytest.raises(InputError, match="nowhere.e57: no such file"):
        read_cloud(tmp_path / "nowhere.e57")


@pytest.mark.parametrize("suffix", [".ply", ".pcd", ".las"])
def test_empty_cloud_is_an_input_error(tmp_path, suffix):
    path = tmp_path / f"empty{suffix}"
    if suffix == ".ply":
        write_ply(path, {"x": np.zeros(0), "y": np.zeros(0), "z": np.zeros(0)}, text=False)
    elif suffix == ".pcd":
        pypcd4.PointCloud.from_xyz_points(np.zeros((0, 3), np.float32)).save(str(path))
    else:
        write_las(path, np.zeros((0, 3)), np.zeros(0, np.uint16))
    with pytest.raises(InputError, match=f"empty\\{suffix}: holds no valid points"):
        read_cloud(path)


def test_error_message_names_the_file(tmp_path):
    path = tmp_path / "surveyor_export_2026.ply"
    path.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 10\n"
                     b"property float x\nproperty float y\nproperty float z\nend_header\n"
                     + b"\0" * 50)
    with pytest.raises(InputError) as err:
        read_cloud(path)
    message = str(err.value)
    assert str(path) in message and "\n" not in message and err.value.path == path
