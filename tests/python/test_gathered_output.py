"""How a mission folder stores its gathered clouds (config output): LAZ with the scan index
and the object id, per-scan thinning to output.tls_voxel_m, the full points by option, and
the evaluation reading LAZ and PLY folders alike."""

import json

import laspy
import numpy as np
import pytest
from ess.cli import main
from ess.config import load_config
from ess.errors import InputError
from ess.evaluation.cloud_io import read_cloud
from ess.evaluation.gathered import load_gathered
from ess.keys import coord_to_key
from ess.pointcloud import downsample, first_per_voxel, voxel_groups
from ess.sim.clouds import CloudWriter, find_cloud, read_cloud_file
from ess.sim.laz import SCALE_M

# Half a count from the float32 rows, plus float32's rounding of the decoded value (|x| < 64 m).
WITHIN_SCALE = SCALE_M / 2 + 4e-6


def scans_of_points(rng, n_scans=3, n=4000):
    """Clouds with clumps (many points per 5 mm voxel) and lone points, per scan."""
    clouds = []
    for _ in range(n_scans):
        centres = rng.uniform(-10, 30, (n // 8, 3))
        clumps = np.repeat(centres, 4, axis=0) + rng.normal(0, 0.001, (n // 2, 3))
        clouds.append((np.r_[clumps, rng.uniform(-10, 30, (n // 2, 3))],
                       rng.integers(-4, 200, n).astype(np.int32)))
    return clouds


def test_laz_keeps_scan_object_id_and_coordinates_within_the_scale(tmp_path):
    rng = np.random.default_rng(0)
    clouds = scans_of_points(rng)
    path = tmp_path / "tls.laz"
    with CloudWriter(path, scans=True) as writer:  # voxel 0: every point
        for k, (points, ids) in enumerate(clouds):
            assert writer.append(points, ids, scan=k) == len(points)
    got, ids, scan = read_cloud_file(path)
    want = np.concatenate([p for p, _ in clouds]).astype(np.float32).astype(np.float64)
    assert np.abs(got - want).max() <= WITHIN_SCALE
    assert (ids == np.concatenate([i for _, i in clouds])).all()
    assert scan.tolist() == sum(([k] * len(p) for k, (p, _) in enumerate(clouds)), [])
    # What another tool sees: LAS 1.4, scaled coordinates, the two extra dimensions, and the
    # scan again as point_source_id (1-based: 0 means unset in LAS).
    las = laspy.read(path)
    assert las.header.version.minor == 4 and las.header.are_points_compressed
    assert list(las.point_format.extra_dimension_names) == ["object_id", "scan"]
    assert np.allclose(las.header.scales, SCALE_M)
    assert (np.asarray(las.point_source_id) == scan + 1).all()
    assert las.header.point_count == len(want)
    assert np.allclose(las.header.mins, got.min(axis=0), atol=1e-4)
    # ess evaluate --cloud reads the same through the surveyor's LAS reader.
    cloud = read_cloud(path)
    assert (cloud.scan == scan).all() and (cloud.object_id == ids).all()
    assert np.abs(cloud.points - want).max() <= WITHIN_SCALE
    assert [p.name for p in tmp_path.iterdir()] == ["tls.laz"]  # the hidden file is renamed


def test_points_on_voxel_faces_keep_their_voxel(tmp_path):
    """Layouts use round numbers: many reference points lie exactly on voxel faces, or an ulp
    beside them (ess.world.reference nudges them); LAZ's 0.1 mm cells must not move any of
    them into the neighbour voxel at 0.1, 0.05 or 0.02 m."""
    faces = np.arange(-50, 50, dtype=np.float32) * np.float32(0.1)
    near = np.concatenate([faces, np.nextafter(faces, np.float32(np.inf)),
                           np.nextafter(faces, np.float32(-np.inf)), faces + np.float32(3e-5),
                           faces - np.float32(3e-5)])
    rng = np.random.default_rng(1)
    points = np.stack([near, rng.permutation(near), rng.permutation(near)], axis=1)
    with CloudWriter(tmp_path / "c.laz") as writer:
        writer.append(points)
    got = read_cloud_file(tmp_path / "c.laz")[0]
    for res in (0.1, 0.05, 0.02):
        assert (coord_to_key(got, res) == coord_to_key(points, res)).all(), res


def test_thinning_keeps_each_scans_first_point_per_voxel(tmp_path):
    rng = np.random.default_rng(2)
    clouds = scans_of_points(rng)
    clouds.append((clouds[0][0][:100], clouds[0][1][:100]))  # scan 3 sees scan 0's voxels again
    voxel = 0.005
    with CloudWriter(tmp_path / "tls.laz", scans=True, voxel=voxel) as writer:
        for k, (points, ids) in enumerate(clouds):
            writer.append(points, ids, scan=k)
    got, got_ids, scan = read_cloud_file(tmp_path / "tls.laz")
    for k, (points, ids) in enumerate(clouds):
        mine = scan == k
        inverse, first = voxel_groups(points, voxel)
        keep = np.sort(first)  # the first point of each voxel, in the order measured
        assert mine.sum() == len(keep)
        assert len(keep) < len(points) or k == 3  # the clumps were thinned
        assert np.abs(got[mine] - points[keep].astype(np.float32)).max() <= WITHIN_SCALE
        assert (got_ids[mine] == ids[keep]).all()
        assert len(np.unique(inverse[keep])) == len(keep)  # one point per voxel per scan
    assert (scan == 3).sum() == len(voxel_groups(clouds[3][0], voxel)[1])  # its own, again


def test_full_points_and_ply_by_option(small_world, tmp_path, capsys):
    cfg = tmp_path / "fast.yaml"
    cfg.write_text("planner: {candidate_step_m: 1.0, candidate_offset_m: 0.5, sps: 2}\n"
                   "robot: {inflation_radius_m: 0.4}\ntls: BLK360-0.11\n"
                   "lidar: {h_step_deg: 1.0, v_step_deg: 1.4}\n"
                   "nbs: {max_sps: 2}\n")
    out = tmp_path / "m"
    assert main(["simulate", str(small_world), "-o", str(out), "--config", str(cfg),
                 "--cloud-format", "ply", "--full-points"]) == 0
    assert "tls.ply" in capsys.readouterr().out
    assert find_cloud(out, "tls") == out / "tls.ply"
    assert find_cloud(out, "lidar") == out / "lidar.ply"
    assert not list(out.glob("*.laz")) and not list(out.glob(".*partial"))
    saved = load_config(out / "config.yaml").output
    assert saved.format == "ply" and saved.tls_voxel_m == 0
    scans = [json.loads(line) for line in (out / "journal.jsonl").read_text().splitlines()]
    measured = [e["points"] for e in scans if e["event"] == "scan"]
    _, _, scan = read_cloud_file(out / "tls.ply")
    assert np.bincount(scan).tolist() == measured  # every TLS point was kept
    # --resume takes the mission as it was started: no output options then.
    assert main(["simulate", "--resume", str(out), "--full-points"]) == 2
    assert "give no --full-points" in capsys.readouterr().err


@pytest.mark.parametrize(("key", "value", "says"), [
    ("output.format", "las", "output.format"),
    ("output.tls_voxel_m", -0.01, "tls_voxel_m"),
    ("output.tls_voxel_m", "nan", "tls_voxel_m"),
    ("output.voxel", 0.01, "voxel"),
])
def test_bad_output_values_name_the_field(key, value, says):
    with pytest.raises(InputError, match=says):
        load_config(overrides={key: value})


def write_folder(folder, fmt, clouds):
    with CloudWriter(folder / f"tls.{fmt}", scans=True) as writer:
        for k, (points, ids) in enumerate(clouds):
            writer.append(points, ids, scan=k)


def test_evaluation_reads_laz_and_ply_folders_alike(tmp_path):
    clouds = scans_of_points(np.random.default_rng(4))
    for fmt in ("laz", "ply"):
        (tmp_path / fmt).mkdir()
        write_folder(tmp_path / fmt, fmt, clouds)
    laz, ply = load_gathered(tmp_path / "laz"), load_gathered(tmp_path / "ply")
    assert laz.source.name == "tls.laz" and ply.source.name == "tls.ply"
    assert laz.scans == ply.scans == 3 and (laz.scan == ply.scan).all()
    assert laz.points.dtype == np.float32
    assert np.abs(laz.points.astype(np.float64) - ply.points).max() <= WITHIN_SCALE
    assert [len(g) for g in laz.groups([1, 2])] == [len(g) for g in ply.groups([1, 2])]
    # The frontier baseline's folder: gathered.laz, no scans.
    (tmp_path / "frontier").mkdir()
    with CloudWriter(tmp_path / "frontier" / "gathered.laz") as writer:
        writer.append(clouds[0][0], clouds[0][1])
    gathered = load_gathered(tmp_path / "frontier")
    assert gathered.source.name == "gathered.laz" and gathered.scan is None
    assert len(gathered.points) == len(clouds[0][0])


def test_a_broken_laz_is_one_clean_error(tmp_path):
    clouds = scans_of_points(np.random.default_rng(5), n_scans=1, n=40000)
    write_folder(tmp_path, "laz", clouds)
    path = tmp_path / "tls.laz"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="tls.laz"):
        load_gathered(tmp_path)


@pytest.mark.parametrize("voxel", [0.005, 0.05, 1e-9])  # 1e-9: the huge-extent row path
def test_first_per_voxel_is_downsamples_first_points(voxel):
    rng = np.random.default_rng(6)
    points = np.repeat(rng.uniform(-3, 3, (500, 3)), 3, axis=0)
    points += rng.normal(0, 0.002, points.shape)
    points[::97] = np.nan  # dropped, as downsample drops them
    _, want = downsample(points, voxel, method="first", return_index=True)
    assert (first_per_voxel(points, voxel) == np.sort(want)).all()
    assert len(first_per_voxel(np.zeros((0, 3)), voxel)) == 0
