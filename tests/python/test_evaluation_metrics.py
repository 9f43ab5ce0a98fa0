"""The pure parts of the evaluation (§3.6.2): confusion matrices, localisation error, the
world's objects, the gathered cloud and its scan index."""

import json
import math

import numpy as np
import pytest
from ess.errors import InputError
from ess.evaluation.classification import Confusion, confusion, confusion_table
from ess.evaluation.gathered import load_gathered
from ess.evaluation.localisation import read_localisation
from ess.evaluation.objects import object_points, read_objects, true_shifts
from ess.mission_files import write_localisation
from ess.sim.clouds import CloudWriter
from ess.world.reference import read_ply, read_scans_ply


def test_confusion_counts_and_scores_like_table_4_1():
    # 250 objects, 9 truly shifted by >= 0.1 m; estimates: the shifted ones found, 34 others
    # above 0.01 m (Naex 2 at 0.01 m: TN 222, FP 19 ... here a hand-made case).
    rng = np.random.default_rng(0)
    true = np.zeros((250, 2))
    true[:9, 0] = 0.15
    est = rng.normal(0, 0.004, (250, 2))
    est[:9] += true[:9]
    est[9:43, 1] = 0.015  # 34 false alarms at 0.01 m, none at 0.02 m
    ok = np.ones(250, bool)
    c = confusion(est, true, ok, 0.01)
    assert (c.tp, c.fn) == (9, 0)
    assert c.fp >= 34 and c.tn == 241 - c.fp
    c2 = confusion(est, true, ok, 0.02)
    assert (c2.tn, c2.fp, c2.fn, c2.tp) == (241, 0, 0, 9)
    assert c2.accuracy == 1.0 and c2.sensitivity == 1.0 and c2.precision == 1.0
    assert c.precision == pytest.approx(9 / (9 + c.fp))
    assert c.accuracy == pytest.approx((9 + c.tn) / 250)


def test_not_evaluable_objects_are_left_out_and_counted():
    est = np.array([[0.2, 0.0], [np.nan, np.nan], [0.0, 0.0]])
    true = np.array([[0.2, 0.0], [0.3, 0.0], [0.0, 0.0]])
    c = confusion(est, true, np.array([True, False, True]), 0.05)
    assert (c.tn, c.fp, c.fn, c.tp, c.not_evaluable) == (1, 0, 0, 1, 1)


def test_border_decides_which_true_shifts_count():
    true = np.array([[0.008, 0.0], [0.03, 0.0], [0.0, -0.2]])
    est = true.copy()
    table = confusion_table(est, true, np.ones(3, bool), (0.005, 0.02), (0.01, 0.05))
    assert table["none"]["0.005"].tp == 3
    assert table["0.01"]["0.005"].fp == 1  # 8 mm is "not shifted" at a 1 cm border
    assert table["0.05"]["0.02"].as_dict()["tp"] == 1
    assert math.isnan(Confusion(0, 0, 0, 0).accuracy)


def test_localisation_error_from_the_mission_file(tmp_path):
    rows = [(float(t), 1.0 + t, 2.0, 0.7, math.pi - 0.01, 1.0 + t + 0.02, 1.97, 0.7,
             -math.pi + 0.01) for t in range(5)]
    write_localisation(rows, tmp_path / "localisation.csv")
    loc = read_localisation(tmp_path / "localisation.csv")
    assert loc.error[:, 0] == pytest.approx(0.02, abs=1e-5)
    assert loc.error[:, 1] == pytest.approx(-0.03, abs=1e-5)
    assert loc.error[:, 3] == pytest.approx(0.02, abs=1e-4)  # wrapped across ±π
    assert loc.summary()["x"]["rms"] == pytest.approx(0.02, abs=1e-5)
    (tmp_path / "bad.csv").write_text("t,x\n1,2\n")
    with pytest.raises(InputError, match="bad.csv"):
        read_localisation(tmp_path / "bad.csv")


def test_objects_and_true_shifts_match_by_name(small_world, tmp_path):
    objs = read_objects(small_world)
    assert objs.names[0] == "robot1" and objs.poses.shape == (len(objs), 6)
    moved = type(objs)(objs.names[::-1], objs.kinds[::-1], objs.poses[::-1].copy())
    moved.poses[-1, 0] += 0.15  # robot1, last row in the moved copy
    shifts = true_shifts(objs, moved)
    assert shifts[0] == pytest.approx([0.15, 0.0])
    assert np.abs(shifts[1:]).max() == 0
    other = type(objs)(["x"], ["closet"], np.zeros((1, 6)))
    with pytest.raises(InputError, match="not in the truth"):
        true_shifts(objs, other)


def test_object_points_groups_by_id_without_the_shell():
    pts = np.arange(18, dtype=np.float32).reshape(6, 3)
    ids = np.array([1, -1, 0, 1, -3, 0])
    groups = object_points(pts, ids, 3)
    assert [len(g) for g in groups] == [2, 2, 0]
    assert groups[1][:, 0].tolist() == [0.0, 9.0]


def test_tls_ply_carries_the_scan_index(tmp_path):
    w = CloudWriter(tmp_path / "tls.ply", scans=True)
    w.append(np.ones((3, 3)), np.array([4, 5, 6]), scan=0)
    w.append(np.full((2, 3), 2.0), None, scan=1)
    w.close()
    pts, ids, scan = read_scans_ply(tmp_path / "tls.ply")
    assert scan.tolist() == [0, 0, 0, 1, 1] and ids[:3].tolist() == [4, 5, 6]
    assert len(read_ply(tmp_path / "tls.ply")[0]) == 5  # the plain reader reads it too
    g = load_gathered(tmp_path)
    assert g.scans == 2 and len(g.first(1)) == 3
    assert [len(p) for p in g.groups([1, 2])] == [3, 2]


def test_old_tls_ply_gets_its_scan_index_from_the_journal(tmp_path):
    w = CloudWriter(tmp_path / "tls.ply")
    w.append(np.ones((4, 3)))
    w.append(np.ones((6, 3)))
    w.close()
    lines = [{"event": "scan", "index": i, "points": n} for i, n in enumerate((4, 6), 1)]
    (tmp_path / "journal.jsonl").write_text("".join(json.dumps(e) + "\n" for e in lines))
    g = load_gathered(tmp_path)
    assert g.scan.tolist() == [0] * 4 + [1] * 6


def test_a_mission_without_gathered_points_is_refused(tmp_path):
    CloudWriter(tmp_path / "tls.ply", scans=True).close()
    with pytest.raises(InputError, match="no gathered points"):
        load_gathered(tmp_path)
