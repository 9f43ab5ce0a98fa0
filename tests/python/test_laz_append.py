"""A LAZ cloud grows scan by scan (ess.sim.laz_append): valid after every flush, and a resume
gives the file back byte for byte as it was at the checkpoint, also after a kill in the
middle of a later append."""

import laspy
import numpy as np
import pytest
from ess.errors import InputError
from ess.sim.clouds import CloudWriter, read_cloud_file
from ess.sim.laz import read_laz

WITHIN_SCALE = 1e-4 / 2 + 4e-6  # half a LAZ count plus float32's rounding (|x| < 64 m)


def scan_clouds(n_scans=4, n=70_000, seed=0):
    """More points per scan than a LAZ chunk (50 000), so chunks end inside scans."""
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-20, 40, (n + 1234 * k, 3)), rng.integers(-3, 90, n + 1234 * k))
            for k in range(n_scans)]


def write(path, clouds, scans_from=0):
    """Appends the clouds as scans scans_from, ... and flushes after each."""
    for k, (points, ids) in enumerate(clouds, scans_from):
        path.append(points, ids, scan=k)
        path.flush()


def test_a_growing_laz_is_complete_after_every_flush(tmp_path):
    clouds = scan_clouds()
    writer = CloudWriter(tmp_path / "tls.laz", scans=True)
    for k, (points, ids) in enumerate(clouds):
        writer.append(points, ids, scan=k)
        writer.flush()
        got, got_ids, scan = read_laz(writer.partial_path)
        want = np.concatenate([p for p, _ in clouds[:k + 1]])
        assert len(got) == len(want) == laspy.open(writer.partial_path).header.point_count
        assert np.abs(got - want).max() <= WITHIN_SCALE
        assert (got_ids == np.concatenate([i for _, i in clouds[:k + 1]])).all()
        assert np.bincount(scan).tolist() == [len(p) for p, _ in clouds[:k + 1]]
    writer.close()
    assert [p.name for p in tmp_path.iterdir()] == ["tls.laz"]


@pytest.mark.parametrize("damage", ["flushed", "killed mid-append", "cut short"])
def test_reopen_gives_the_file_back_as_at_the_checkpoint(tmp_path, damage):
    clouds = scan_clouds()
    writer = CloudWriter(tmp_path / "tls.laz", scans=True)
    write(writer, clouds[:2])
    state = writer.sync()
    at_checkpoint = writer.partial_path.read_bytes()
    if damage == "flushed":  # the mission went on, then was killed between scans
        write(writer, clouds[2:], scans_from=2)
    else:  # killed while the appender rewrote the last chunk: its bytes and the table torn
        writer.append(*clouds[2], scan=2)
        writer._body.drop()
        data = bytearray(writer.partial_path.read_bytes())
        last = state[2][1]  # the last chunk's first byte at the checkpoint
        data[last:last + 5000] = np.random.default_rng(1).bytes(5000)
        writer.partial_path.write_bytes(data if damage != "cut short" else data[:last + 17])
    resumed = CloudWriter.reopen(tmp_path / "tls.laz", *state)
    assert resumed.partial_path.read_bytes() == at_checkpoint
    assert resumed.count == sum(len(p) for p, _ in clouds[:2])
    # The resumed mission writes the rest: the same file as one that never stopped.
    write(resumed, clouds[2:], scans_from=2)
    resumed.close()
    whole = CloudWriter(tmp_path / "whole" / "tls.laz", scans=True)
    write(whole, clouds)
    whole.close()
    assert (tmp_path / "tls.laz").read_bytes() == (tmp_path / "whole" / "tls.laz").read_bytes()


def test_reopen_takes_back_a_cloud_already_put_in_place(tmp_path):
    """A mission stopped by an error after its checkpoint had closed its clouds."""
    clouds = scan_clouds(n_scans=2, n=30_000)
    writer = CloudWriter(tmp_path / "lidar.laz")
    writer.append(*clouds[0])
    state = writer.sync()
    writer.append(*clouds[1])
    writer.close()
    resumed = CloudWriter.reopen(tmp_path / "lidar.laz", *state)
    assert not (tmp_path / "lidar.laz").exists()
    resumed.close()
    got, ids, scan = read_cloud_file(tmp_path / "lidar.laz")
    assert len(got) == len(clouds[0][0]) and scan is None
    assert (ids == clouds[0][1]).all()


def test_an_empty_cloud_and_a_cloud_shorter_than_its_checkpoint(tmp_path):
    writer = CloudWriter(tmp_path / "tls.laz", scans=True)
    state = writer.sync()  # nothing appended yet: resumes to an empty file
    resumed = CloudWriter.reopen(tmp_path / "tls.laz", *state)
    assert resumed.close().stat().st_size > 0
    assert len(read_cloud_file(tmp_path / "tls.laz")[0]) == 0
    writer = CloudWriter(tmp_path / "b" / "tls.laz", scans=True)
    write(writer, scan_clouds(n_scans=2))
    state = writer.sync()
    writer._body.drop()
    writer.partial_path.write_bytes(writer.partial_path.read_bytes()[:1000])
    with pytest.raises(InputError, match=r"tls\.laz.*shorter than at the checkpoint"):
        CloudWriter.reopen(tmp_path / "b" / "tls.laz", *state)
