"""Missions that survive a kill: `ess simulate` killed with SIGKILL (and once with Ctrl-C) at
a dozen points covering every phase, resumed each time with `--resume`, ends with the same
scans, journal, clouds, models and scores as the run that was never interrupted."""

import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from ess.checkpoint import CHECKPOINT
from ess.journal import KILL_AFTER_EVENT, Journal, read_journal
from ess.sim.clouds import NO_OBJECT, CloudWriter, read_cloud_file
from ess.world.reference import read_scans_ply

# A small, fast mission: 3 PK + 3 NBS scans with a coarse LiDAR.
CONFIG = """\
planner: {candidate_step_m: 1.0, candidate_offset_m: 0.5, sps: 3}
robot: {inflation_radius_m: 0.4}
tls: BLK360-0.11
lidar: {h_step_deg: 1.0, v_step_deg: 1.4}
nbs: {candidates: 20, min_candidates: 5, neighbourhood_m: 8.0, gain_step_deg: 2.0,
      gain_threshold: 50, max_sps: 6, lidar_spacing_m: 1.5}
"""
SAME_FILES = ["coverage.csv", "tls.laz", "lidar.laz", "static.bt", "dynamic.bt",
              "trajectory.csv", "localisation.csv"]
LAS_DATE = slice(90, 94)  # the LAS header's creation day and year: the day it was written
WALL_CLOCK = {"compute_s"}  # the only journal field that is not simulated


def ess(*argv, kill_after: str | None = None) -> subprocess.Popen:
    """`ess ARGV`; kill_after 'N' or 'N:INT': it kills itself right after journal event N."""
    env = dict(os.environ)
    env.pop(KILL_AFTER_EVENT, None)
    if kill_after is not None:
        env[KILL_AFTER_EVENT] = kill_after
    # Ctrl-C must reach it: a shell without job control starts background jobs (CI) with
    # SIGINT ignored, and Python then keeps it ignored.
    return subprocess.Popen([sys.executable, "-m", "ess.cli", *map(str, argv)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def same_file(a: Path, b: Path) -> bool:
    """Byte for byte; a LAZ file but for its creation date (a mission may cross midnight)."""
    x, y = bytearray(a.read_bytes()), bytearray(b.read_bytes())
    if a.suffix == ".laz":
        x[LAS_DATE] = y[LAS_DATE] = b"\0" * 4
    return x == y


def events(folder: Path) -> list[dict]:
    """The journal as a run that was never interrupted writes it."""
    path = folder / "journal.jsonl"
    if not path.is_file():
        return []
    return [{k: v for k, v in e.items() if k not in WALL_CLOCK}
            for e in read_journal(path) if e["event"] != "resume"]


def killed(proc: subprocess.Popen, n_events: int) -> None:
    """The run died of its kill (SIGKILL, or Ctrl-C: exit 130), not of anything else."""
    code = proc.wait(600)
    assert code in (-signal.SIGKILL, 130), f"exit {code} at event {n_events}: {proc.stderr.read()}"


def resumed_by(folder: Path, pid: int) -> bool:
    return any(e["event"] == "resume" and e.get("pid") == pid
               for e in read_journal(folder / "journal.jsonl"))


def kill_mid_work(proc: subprocess.Popen, folder: Path, after_s: float) -> None:
    """SIGKILL at a moment no event marks (in a ray cast, a model update, a checkpoint's
    write), after_s once the resumed run has cut its files back."""
    deadline = time.monotonic() + 300
    while not resumed_by(folder, proc.pid):
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline, "no progress"
        time.sleep(0.01)
    time.sleep(after_s)
    proc.send_signal(signal.SIGKILL)
    killed(proc, -1)


def kill_points(reference: list[dict]) -> list[int]:
    """Journal positions to kill after: every phase of the mission, several times."""
    def where(pred, every=1):
        return [i for i, e in enumerate(reference) if pred(e)][::every]

    points = (where(lambda e: e["event"] == "goal" and e["kind"] == "pk")  # PK driving
              + where(lambda e: e["event"] == "scan")[1::2]  # scanning
              + where(lambda e: e["event"] == "static_update")[:2]  # static update
              + where(lambda e: e["event"] == "decision")  # NBS decision
              + where(lambda e: e["event"] == "goal" and e["kind"] == "nbs")[:1]
              + where(lambda e: e.get("to") == "END_OF_EXPERIMENT"))  # going home
    return sorted(set(points))


@pytest.fixture(scope="module")
def setup(small_world, tmp_path_factory):
    root = tmp_path_factory.mktemp("resume")
    (root / "config.yaml").write_text(CONFIG)
    ref = root / "ref"
    proc = ess("simulate", small_world, "-o", ref, "--config", root / "config.yaml",
               "--seed", "1")
    assert proc.wait(600) == 0, proc.stderr.read()
    return root, ref


def test_killed_everywhere_resumes_to_the_same_mission(small_world, setup):
    root, ref = setup
    reference = events(ref)
    points = kill_points(reference)
    assert len(points) >= 10, Counter(e["event"] for e in reference)
    out = root / "killed"
    # Each run kills itself right after one event of the reference journal (one by Ctrl-C:
    # the mission closes its files, and must still go on), and one resumed run is killed
    # from outside in the middle of its work.
    args = [small_world, "-o", out, "--config", root / "config.yaml", "--seed", "1"]
    for k, i in enumerate(points):
        if k == 1:  # at the latest at this kill point: the next run must still reach it
            kill_mid_work(ess("simulate", "--resume", out, kill_after=str(i)), out, after_s=0.5)
        how = f"{i}:INT" if k == len(points) // 2 else str(i)
        proc = ess("simulate", *args, kill_after=how) if k == 0 else ess(
            "simulate", "--resume", out, kill_after=how)
        killed(proc, i)
        seen = events(out)
        assert len(seen) > i and seen == reference[:len(seen)], f"journal after kill {k}"
    proc = ess("simulate", "--resume", out)
    assert proc.wait(600) == 0, proc.stderr.read()

    # A resume line is cut with the rest when the next kill comes before the next scan.
    resumed = [e for e in read_journal(out / "journal.jsonl") if e["event"] == "resume"]
    assert 1 <= len(resumed) <= len(points)
    assert [e["scans"] for e in resumed] == sorted({e["scans"] for e in resumed})
    assert events(out) == reference
    for name in SAME_FILES:
        assert same_file(out / name, ref / name), name
    # Nothing half-written or left over: no checkpoint of a finished mission, no partials.
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in ref.iterdir())


def test_point_mission_resumes(small_world, tmp_path):
    (tmp_path / "config.yaml").write_text(CONFIG + "mission: {mode: point}\n")
    ref, out = tmp_path / "ref", tmp_path / "killed"
    args = ["--config", tmp_path / "config.yaml", "--seed", "2"]
    assert ess("simulate", small_world, "-o", ref, *args).wait(600) == 0
    reference = events(ref)
    scans = [i for i, e in enumerate(reference) if e["event"] == "scan"]
    proc = ess("simulate", small_world, "-o", out, *args, kill_after=str(scans[1]))
    killed(proc, scans[1])
    proc = ess("simulate", "--resume", out, kill_after=str(scans[3]))
    killed(proc, scans[3])
    proc = ess("simulate", "--resume", out)
    assert proc.wait(600) == 0, proc.stderr.read()
    assert events(out) == reference
    for name in ("coverage.csv", "tls.laz", "static.bt", "dynamic.bt"):
        assert same_file(out / name, ref / name), name


def test_resume_refuses_what_it_cannot_go_on_with(setup, tmp_path):
    root, ref = setup
    finished = ess("simulate", "--resume", ref)  # a finished mission keeps no checkpoint
    assert finished.wait(60) == 2
    err = finished.stderr.read()
    assert "no checkpoint to resume from" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1

    both = ess("simulate", "--resume", ref, "-o", tmp_path / "x", "--seed", "3")
    assert both.wait(60) == 2
    assert "give no -o, --seed" in both.stderr.read()

    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / CHECKPOINT).write_bytes(b"\x80\x05not a pickle at all")
    bad = ess("simulate", "--resume", broken)
    assert bad.wait(60) == 2
    err = bad.stderr.read()
    assert "unreadable checkpoint" in err and "Traceback" not in err


def test_journal_reopen_cuts_back_to_the_checkpoint(tmp_path):
    path = tmp_path / "journal.jsonl"
    journal = Journal(path)
    journal.write("scan", index=1)
    length = journal.sync()
    journal.write("scan", index=2)
    journal._file.write('{"event": "torn')  # a kill in the middle of a line
    journal._file.flush()
    again = Journal.reopen(path, length)
    again.write("scan", index=2)
    again.close()
    assert [e["index"] for e in read_journal(path)] == [1, 2]
    with pytest.raises(Exception, match="shorter than at the checkpoint"):
        Journal.reopen(path, 10_000)


def test_ply_reopen_cuts_back_and_takes_back_a_closed_cloud(tmp_path):
    writer = CloudWriter(tmp_path / "tls.ply", scans=True)
    writer.append(np.ones((5, 3)), scan=0)
    state = writer.sync()
    writer.append(np.full((7, 3), 2.0), scan=1)  # after the checkpoint: dropped on resume
    writer.close()  # the mission was stopped by an error and closed its files
    again = CloudWriter.reopen(tmp_path / "tls.ply", *state)
    again.append(np.full((2, 3), 3.0), scan=1)
    again.close()
    points, _, scan = read_scans_ply(tmp_path / "tls.ply")
    assert len(points) == 7
    assert np.allclose(points[:5], 1.0) and np.allclose(points[5:], 3.0)
    assert scan.tolist() == [0] * 5 + [1] * 2
    assert not list(tmp_path.glob(".*partial"))


def test_laz_reopen_takes_back_a_closed_cloud_to_the_same_file(tmp_path):
    """A LAZ put into place is taken back and cut to the checkpoint, and the resumed
    writer's LAZ is the uninterrupted one's, byte for byte but the date."""
    rng = np.random.default_rng(3)
    first, later = rng.uniform(-20, 40, (5000, 3)), rng.uniform(-20, 40, (3000, 3))
    ids = rng.integers(-3, 50, 5000)

    def write(path, stop_after_first: bool):
        writer = CloudWriter(path, scans=True, voxel=0.005)
        writer.append(first, ids, scan=0)
        if stop_after_first:
            state = writer.sync()
            writer.append(np.full((7, 3), 2.0), scan=1)  # after the checkpoint: dropped
            writer.close()
            writer = CloudWriter.reopen(path, *state)
        writer.append(later, scan=1)
        writer.close()

    write(tmp_path / "a" / "tls.laz", False)
    write(tmp_path / "b" / "tls.laz", True)
    assert same_file(tmp_path / "a" / "tls.laz", tmp_path / "b" / "tls.laz")
    points, got_ids, scan = read_cloud_file(tmp_path / "b" / "tls.laz")
    assert scan.tolist() == [0] * 5000 + [1] * 3000  # 5 mm voxels: nothing to thin here
    # half a count (0.05 mm) from the float32 rows, plus float32's rounding of the result
    stored = np.r_[first, later].astype(np.float32).astype(np.float64)
    assert np.abs(points - stored).max() <= 5e-5 + 4e-6
    assert (got_ids[:5000] == ids).all() and (got_ids[5000:] == NO_OBJECT).all()
    assert [p.name for p in (tmp_path / "b").iterdir()] == ["tls.laz"]
