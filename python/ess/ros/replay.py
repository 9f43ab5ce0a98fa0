"""`ess replay BAG -o DIR`: the dynamic model and the NBS decisions again, offline (no ROS).

A bag recorded by `ess sim-robot --record` or `ess robot --record` holds the LiDAR clouds,
the poses and the node's journal (the events topic). The journal's `setup` line has the
config, the seed and the prior's resolution and floor; its `scan` and `decision` lines say
after how many clouds they happened. The replay feeds the clouds through the node's own
intake (ess.ros.intake: same selection, same transform, same conversion) into a new NBS
phase, adds each scan where the journal says, asks for each decision again and compares it
with the live one. With the same clouds in the same order the models are the same. A
mission of `planner.part_mode: sequential` journals its part map (`parts`), so its NBS
decisions are restricted to the same parts again.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import yaml

from ess.config import load_config
from ess.errors import InputError
from ess.fileio import atomic_path, output_folder
from ess.journal import Journal
from ess.mission_files import write_models
from ess.planning.division import PartMap
from ess.planning.nbs import NbsPhase
from ess.ros.bag import read_bag
from ess.ros.intake import CloudIntake
from ess.ros.messages import POSE_TYPES, pose_of
from ess.ros.pointcloud2 import stamp_ns

CLOUD_TYPE = "sensor_msgs/msg/PointCloud2"
SAME_M = 1e-6  # decisions whose targets differ by less are the same


def _journal(bag: Path, topic: str) -> list[dict]:
    events = []
    for i, m in enumerate(read_bag(bag, {topic: "std_msgs/msg/String"})):
        try:
            events.append(json.loads(m.msg.data))
        except json.JSONDecodeError:
            raise InputError(f"message {i} is no journal line (JSON)", path=bag,
                             field=topic) from None
    if not events or events[0].get("event") != "setup":
        raise InputError("no `setup` line first on the events topic: not recorded from the "
                         "start of an `ess robot` mission", path=bag, field=topic)
    return events


class _Feed:
    """The bag's clouds and poses through the intake, one used cloud at a time."""

    def __init__(self, bag: Path, config, intake: CloudIntake):
        ros = config.ros
        self.lidar, self.pose = ros.lidar_topic, ros.pose_topic
        self.messages = read_bag(bag, {self.lidar: CLOUD_TYPE,
                                       self.pose: POSE_TYPES[ros.pose_type]})
        self.intake, self.ready = intake, []
        self.first_ns = 0

    def next_cloud(self):
        """The next cloud the node would have used, or None at the bag's end."""
        while not self.ready:
            m = next(self.messages, None)
            if m is None:
                return None
            if m.topic == self.pose:
                self.intake.add_pose(*pose_of(m.msg))
            elif stamp_ns(m.msg.header) >= self.first_ns:  # earlier ones never reached it
                self.intake.add_cloud(stamp_ns(m.msg.header), m.msg)
            self.ready = self.intake.ready()
        return self.ready.pop(0)


def replay(bag, out, config_path=None) -> dict:
    """Replays `bag` into the new folder `out`; returns the report of replay.json."""
    bag, out = Path(bag), Path(out)
    if out.exists() and any(out.iterdir()):
        raise InputError("output folder exists and is not empty (choose a new one)", path=out)
    topics = load_config(config_path).ros
    events = _journal(bag, topics.events_topic)
    setup = events[0]
    started = time.perf_counter()
    with output_folder(out) as tmp:
        (tmp / "config.yaml").write_text(yaml.safe_dump(setup["config"], sort_keys=False))
        config = load_config(tmp / "config.yaml")
        phase = NbsPhase(config, setup["resolution"], setup["floor_z"], setup["start"],
                         np.random.default_rng(setup["seed"]))
        intake = CloudIntake(config, source=f"{bag}: topic {config.ros.lidar_topic}")
        feed = _Feed(bag, config, intake)
        first = next((e for e in events if e["event"] == "first_cloud"), None)
        feed.first_ns = first["stamp_ns"] if first else 0

        def feed_until(n: int | None) -> None:
            while n is None or phase.clouds < n:
                cloud = feed.next_cloud()
                if cloud is None:
                    if n is not None:
                        raise InputError(f"the journal counts {n} clouds, the bag has "
                                         f"{phase.clouds} the node would use", path=bag,
                                         field=config.ros.lidar_topic)
                    return
                phase.add_cloud(cloud.points, cloud.sensor_pose)

        report = {"bag": str(bag), "scans": 0, "decisions": 0, "decisions_same": 0,
                  "different": [], "parts": 0}
        with Journal(tmp / "journal.jsonl") as journal:
            for e in events:
                kind = e["event"]
                if kind == "scan":
                    feed_until(e["clouds"])
                    phase.add_scan((e["x"], e["y"], e["z"]), prior=e["phase"] == "PK")
                    report["scans"] += 1
                elif kind == "decision":
                    if "clouds" in e:
                        feed_until(e["clouds"])
                    phase.finish_prior()
                    d = phase.next_scan()
                    same = d.action == e["action"] and (
                        d.target is None or (abs(d.target[0] - e["x"]) < SAME_M and
                                             abs(d.target[1] - e["y"]) < SAME_M))
                    report["decisions"] += 1
                    report["decisions_same"] += int(same)
                    if not same:
                        report["different"].append({"live": e, "replay": d.action})
                    journal.write("decision", action=d.action, reason=d.reason, gain=d.gain,
                                  same=same, **({"x": d.target[0], "y": d.target[1]}
                                                if d.target else {}))
                elif kind == "rejected":
                    phase.reject((e["x"], e["y"]))
                elif kind == "parts":
                    try:
                        parts = PartMap.from_record(e)
                        pk, max_sps = [tuple(p) for p in e["pk"]], int(e["max_sps"])
                    except KeyError as ex:
                        raise InputError(f"the parts record has no {ex.args[0]!r}", path=bag,
                                         field=config.ros.events_topic) from None
                    except (ValueError, TypeError) as ex:
                        raise InputError(str(ex), path=bag,
                                         field=config.ros.events_topic) from None
                    phase.use_parts(parts, pk, max_sps)
                    report["parts"] = parts.k
            stop = next((e for e in reversed(events) if e["event"] == "stop"), None)
            feed_until(stop["clouds"] if stop and "clouds" in stop else None)
        write_models(phase, tmp)
        counts = intake.counts
        report.update(clouds=counts.received, clouds_used=counts.used,
                      clouds_no_pose=counts.no_pose, model_clouds=phase.clouds,
                      compute_s=round(time.perf_counter() - started, 3))
        with atomic_path(tmp / "replay.json") as path:
            path.write_text(json.dumps(report, indent=2) + "\n")
    return report
