"""`ess replay` on bad bags: one line naming the bag and the topic, status 2, no output."""

import json

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")

from ess.cli import main  # noqa: E402
from ess.config import config_to_dict, load_config  # noqa: E402
from ess.ros.bag import BagRecorder  # noqa: E402
from ess.ros.messages import pose_message, recorded_topics  # noqa: E402
from ess.ros.pointcloud2 import ros_cloud, stamp_msg  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from std_msgs.msg import String  # noqa: E402

S = 10**9


def journal_line(**record):
    return serialize_message(String(data=json.dumps(record)))


def bag(tmp_path, cut_cloud=False, events=True, parts=None):
    """A one-cloud mission bag: setup line, pose, a cloud (optionally cut short), stop;
    with `parts` (a journal record) a sequential-parts mission's `parts` line."""
    config = load_config(overrides={"planner.part_mode": "sequential", "planner.parts": 2}
                         if parts else None)
    ros = config.ros
    path = tmp_path / "bag"
    with BagRecorder(path) as rec:
        topics = recorded_topics(config)
        for topic, msgtype in topics.items():
            if events or topic != ros.events_topic:
                rec.add_topic(topic, msgtype)
        if events:
            rec.write(ros.events_topic, S, journal_line(
                event="setup", seed=0, resolution=0.1, floor_z=0.0, start=[0.0, 0.0],
                config=config_to_dict(config)))
        if parts:
            rec.write(ros.events_topic, S + 1, journal_line(event="parts", **parts))
        rec.write(ros.pose_topic, 2 * S, serialize_message(pose_message(
            ros.pose_type, 0.0, 0.0, 0.0, 0.0, "map", stamp_msg(2 * S))))
        raw = serialize_message(ros_cloud(np.array([[1.0, 2.0, 0.5]] * 100), "os", 2 * S))
        rec.write(ros.lidar_topic, 2 * S, raw[: len(raw) // 2] if cut_cloud else raw)
        if events:
            rec.write(ros.events_topic, 3 * S, journal_line(event="stop", clouds=1))
    return path


def test_a_good_bag_replays(tmp_path, capsys):
    assert main(["replay", str(bag(tmp_path)), "-o", str(tmp_path / "out")]) == 0
    report = json.loads((tmp_path / "out" / "replay.json").read_text())
    assert report["model_clouds"] == 1 and report["clouds_used"] == 1
    assert (tmp_path / "out" / "dynamic.bt").is_file()


@pytest.mark.parametrize("case, words", [
    ({"events": False}, ["/ess/events", "topic"]),
    ({"cut_cloud": True}, ["/ouster/points", "message 0"]),
])
def test_a_bad_bag_is_one_line_and_status_2(tmp_path, capsys, case, words):
    path = bag(tmp_path, **case)
    assert main(["replay", str(path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err, err
    assert all(w in err for w in words), err
    assert not (tmp_path / "out").exists()  # nothing half-written


def _parts_record():
    from ess.planning.division import PartMap

    labels = np.zeros((40, 60), np.int64)
    labels[:, 30:] = 1
    return {**PartMap(labels, 0.1).to_record(), "pk": [[1.0, 1.0], [4.0, 2.0]], "max_sps": 6}


def test_a_sequential_parts_mission_replays_with_its_part_map(tmp_path):
    assert main(["replay", str(bag(tmp_path, parts=_parts_record())), "-o",
                 str(tmp_path / "out")]) == 0
    report = json.loads((tmp_path / "out" / "replay.json").read_text())
    assert report["parts"] == 2 and report["model_clouds"] == 1


@pytest.mark.parametrize("change", [{"labels": "%%%"}, {"pk": None}, {"max_sps": None}])
def test_a_bad_parts_line_is_one_line_and_status_2(tmp_path, capsys, change):
    record = {k: v for k, v in {**_parts_record(), **change}.items() if v is not None}
    path = bag(tmp_path, parts=record)
    assert main(["replay", str(path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "parts record" in err and "/ess/events" in err, err
    assert not (tmp_path / "out").exists()


def test_a_folder_that_is_no_bag(tmp_path, capsys):
    (tmp_path / "nobag").mkdir()
    assert main(["replay", str(tmp_path / "nobag"), "-o", str(tmp_path / "out")]) == 2
    assert "nobag" in capsys.readouterr().err


def test_replay_and_the_command_line_import_no_rclpy():
    """`ess replay` and `ess --help` work without ROS: only the node's modules import rclpy."""
    import subprocess
    import sys

    code = ("import sys, ess.cli, ess.ros.replay, ess.ros.bag, ess.ros.pointcloud2, "
            "ess.ros.intake; print(sorted(m for m in sys.modules "
            "if m.split('.')[0] in ('rclpy', 'sensor_msgs', 'nav2_msgs')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"
