"""Config: bundled defaults, presets, the user's file and command-line overrides, and one clear
message (file + key + what was expected) for every kind of bad value."""

import dataclasses
import math
import shutil
from pathlib import Path

import ess.config
import pytest
import yaml
from ess.config import (
    SECTIONS,
    Config,
    ScannerConfig,
    config_to_dict,
    load_config,
    save_config,
    scanner_presets,
)
from ess.errors import InputError
from ess.resources import config_path


def test_defaults_load_and_follow_the_thesis():
    c = load_config()
    assert isinstance(c, Config)
    p, r, tls, lidar = c.planner, c.robot, c.tls, c.lidar
    assert p.target_band[0] >= 0.1 and p.target_band[1] > 2.0  # no floor, all machines
    assert p.z_band == (0.1, 0.9) and p.max_redraws == 5 and p.sps == 15  # §3.3.1, §4.3
    assert p.dims == 3 and p.visibility_mode == "tls" and p.first == "start" and p.parts == 1
    assert p.circle == "angle" and p.traversal == "dense" and p.floor_z is None
    assert r.length_m == 1.0 and r.width_m == 0.7 and r.speed_m_s == 1.0  # Husky §2.2.1
    assert r.inflation_m == pytest.approx(math.hypot(0.5, 0.35) + 0.05)
    assert tls.name == "BLK360-0.05" and tls.angular_step_deg == 0.05
    assert (tls.min_range_m, tls.max_range_m, tls.range_noise_m) == (0.6, 60.0, 0.004)
    assert tls.h_fov_deg == 360 and tls.polar_range_deg == (0.0, 150.0)  # 300° over the zenith
    assert tls.height_m == 1.0 and tls.scan_duration_s >= 60  # "several minutes"
    assert lidar.name == "Ouster-OS0" and (lidar.h_step_deg, lidar.v_step_deg) == (0.2, 0.7)
    assert lidar.v_max_deg - lidar.v_min_deg == 90 and lidar.scan_duration_s == 0.1  # 10 Hz
    assert (lidar.min_range_m, lidar.max_range_m) == (0.3, 50.0)
    assert lidar.range_noise_at(0.0) == 0.015 and lidar.range_noise_at(50.0) == 0.05
    with pytest.raises(ValueError, match="h_step_deg and v_step_deg"):
        _ = lidar.angular_step_deg
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.planner.sps = 3


def test_bundled_defaults_are_parsed_once_until_a_file_changes(tmp_path, monkeypatch):
    """A study loads the configuration of each of its runs: the defaults are not parsed again
    each time, but a changed file is, and what one load returns is its own."""
    folder = tmp_path / "config"
    shutil.copytree(config_path(), folder)
    monkeypatch.setattr(ess.config, "config_path", lambda *parts: folder.joinpath(*parts))
    parsed, read = [], ess.config._read_yaml
    monkeypatch.setattr(ess.config, "_read_yaml",
                        lambda path: parsed.append(Path(path).name) or read(path))
    first = load_config()
    assert sorted(parsed) == sorted(p.name for p in folder.glob("*.yaml"))
    parsed.clear()
    assert load_config() == first and load_config(overrides={"planner.sps": 3}).planner.sps == 3
    assert parsed == [] and load_config() == first
    planner = folder / "planner.yaml"
    planner.write_text(planner.read_text().replace("\nsps: 15 ", "\nsps: 31 ", 1))
    assert load_config().planner.sps == 31 and parsed == ["planner.yaml"]


def test_every_bundled_value_has_a_comment():
    for name in ("planner.yaml", "robot.yaml", "scanners.yaml", "nbs.yaml", "control.yaml",
                 "teleop.yaml", "ros.yaml"):
        for line in config_path(name).read_text().splitlines():
            code = line.split("#")[0]
            if ":" in code and code.split(":", 1)[1].strip() != "":
                assert "#" in line, f"{name}: no comment on {line!r}"


@pytest.mark.parametrize("preset", scanner_presets())
def test_every_preset_loads_and_validates(preset):
    c = load_config(overrides={"tls": preset, "lidar": preset})
    for s in (c.tls, c.lidar):
        assert isinstance(s, ScannerConfig) and s.name == preset
        assert 0 <= s.min_range_m < s.max_range_m and s.v_min_deg < s.v_max_deg
        assert s.h_step_deg > 0 and s.v_step_deg > 0 and s.scan_duration_s > 0


def test_blk360_modes():
    steps = {n: load_config(overrides={"tls": n}).tls for n in scanner_presets() if "BLK" in n}
    assert {n: s.angular_step_deg for n, s in steps.items()} == {
        "BLK360-0.03": 0.03, "BLK360-0.05": 0.05, "BLK360-0.11": 0.11}
    # finer steps take longer, everything else is the same scanner
    assert (steps["BLK360-0.03"].scan_duration_s > steps["BLK360-0.05"].scan_duration_s
            > steps["BLK360-0.11"].scan_duration_s)
    assert len({(s.min_range_m, s.max_range_m, s.v_min_deg) for s in steps.values()}) == 1


def write(tmp_path, text):
    path = tmp_path / "user.yaml"
    path.write_text(text)
    return path


def test_user_file_sections_presets_and_shorthand(tmp_path):
    path = write(tmp_path, "planner:\n  sps: 25\n  dims: 2\nrobot: {speed_m_s: 0.5}\n"
                 "tls: {preset: BLK360-0.11, angular_step_deg: 0.2}\nlidar: BLK360-0.03\n")
    c = load_config(path)
    assert c.planner.sps == 25 and c.planner.visibility_mode == "2d" and c.robot.speed_m_s == 0.5
    assert c.tls.name == "BLK360-0.11" and c.tls.h_step_deg == c.tls.v_step_deg == 0.2
    assert c.lidar.name == "BLK360-0.03"
    assert load_config(write(tmp_path, "")) == load_config()  # an empty file changes nothing


def test_overrides_beat_the_file_and_parse_strings(tmp_path):
    path = write(tmp_path, "planner: {sps: 25, seed: 4}\n")
    c = load_config(path, {"planner.sps": "20", "planner.seed": None, "planner.z_band": "[0, 1]",
                           "tls": "BLK360-0.03", "robot.inflation_radius_m": 0.5})
    assert c.planner.sps == 20 and c.planner.seed == 4 and c.planner.z_band == (0.0, 1.0)
    assert c.tls.name == "BLK360-0.03" and c.robot.inflation_m == 0.5
    assert load_config(overrides={"planner.visibility": "forward"}).planner.visibility_mode == \
        "forward"


BAD = [  # (user file, key named in the message, what it expects)
    ("planer: {sps: 3}\n", "planer", "valid sections: planner, robot, nbs, tls, lidar"),
    ("planner: {spz: 3}\n", "planner.spz", "valid keys: z_band"),
    ("tls: {range: 3}\n", "tls.range", "valid keys: name"),
    ("planner: {sps: many}\n", "planner.sps", "an integer >= 1"),
    ("planner: {sps: 2.5}\n", "planner.sps", "an integer"),
    ("planner: {seed: true}\n", "planner.seed", "an integer >= 0"),
    ("tls: {max_range_m: -5}\n", "tls.max_range_m", "a number > 0"),
    ("lidar: {min_range_m: -0.1}\n", "lidar.min_range_m", "a number >= 0"),
    ("tls: {min_range_m: 60}\n", "tls.min_range_m", "min_range_m < max_range_m"),
    ("tls: {v_min_deg: 90}\n", "tls.v_min_deg", "v_min_deg < v_max_deg"),
    ("tls: {h_step_deg: 0}\n", "tls.h_step_deg", "a number > 0"),
    ("planner: {candidate_step_m: -1}\n", "planner.candidate_step_m", "a number > 0"),
    ("planner: {angle_step_2d_deg: .nan}\n", "planner.angle_step_2d_deg", "a number > 0"),
    ("planner: {dims: 4}\n", "planner.dims", "one of 2, 3"),
    ("planner: {first: worst}\n", "planner.first", "one of 'start', 'best'"),
    ("planner: {traversal: octree}\n", "planner.traversal", "one of 'dense', 'castray'"),
    ("planner: {order: shortest}\n", "planner.order", "one of 'improved', 'greedy'"),
    ("planner: {dims: 2, visibility: tls}\n", "planner.visibility", "'2d' (or 'auto')"),
    ("planner: {z_band: [0.9, 0.1]}\n", "planner.z_band", "2 increasing numbers"),
    ("planner: {target_band: [1, 1]}\n", "planner.target_band", "2 increasing numbers"),
    ("planner: {floor_z: low}\n", "planner.floor_z", "a number or null"),
    ("robot: {inflation_radius_m: -1}\n", "robot.inflation_radius_m", ">= 0 or null"),
    ("tls: BLK999\n", "tls", "valid presets: BLK360-0.05"),
    ("robot: fast\n", "robot", "expected a mapping"),
    ("tls: {name: ''}\n", "tls.name", "a non-empty string"),
]


@pytest.mark.parametrize("text,key,expected", BAD, ids=[b[1] + ":" + b[0][:14] for b in BAD])
def test_bad_values_name_file_key_and_expectation(tmp_path, text, key, expected):
    path = write(tmp_path, text)
    with pytest.raises(InputError) as err:
        load_config(path)
    msg = str(err.value)
    assert str(path) in msg and f"'{key}'" in msg and expected in msg, msg
    assert "\n" not in msg


def test_bad_files_and_overrides(tmp_path):
    with pytest.raises(InputError, match="no such config file"):
        load_config(tmp_path / "absent.yaml")
    with pytest.raises(InputError, match="not readable YAML.*line"):
        load_config(write(tmp_path, "planner: {sps: [1\n"))
    with pytest.raises(InputError, match="expected a mapping with sections"):
        load_config(write(tmp_path, "- 1\n- 2\n"))
    with pytest.raises(InputError, match="command line: field 'planner.sps': expected an int"):
        load_config(overrides={"planner.sps": "x"})
    with pytest.raises(InputError, match="command line: field 'plan.sps': unknown section"):
        load_config(overrides={"plan.sps": 3})
    # a pair is blamed on the key the user changed, not on the default beside it
    with pytest.raises(InputError, match="command line: field 'tls.min_range_m'"):
        load_config(write(tmp_path, "tls: {max_range_m: 10}\n"), {"tls.min_range_m": 20})


def test_config_to_dict_round_trips_through_yaml(tmp_path):
    c = load_config(overrides={"planner.sps": 7, "planner.z_band": [0.2, 1.1], "tls": "BLK360-0.11",
                               "planner.floor_z": -0.3, "robot.inflation_radius_m": 0.8})
    d = config_to_dict(c)
    assert set(d) == set(SECTIONS)
    assert d["planner"]["z_band"] == [0.2, 1.1]
    assert yaml.safe_load(yaml.safe_dump(d)) == d
    path = save_config(c, tmp_path / "mission" / "config.yaml")
    assert load_config(path) == c
    assert sorted(p.name for p in path.parent.iterdir()) == ["config.yaml"]  # no temp left


@pytest.mark.parametrize("name", ["ouster points", "/ess//state", "/ess/", "1points", ""])
def test_a_ros_name_that_ros_refuses_is_named(tmp_path, name):
    with pytest.raises(InputError, match="ros.lidar_topic"):
        load_config(write(tmp_path, f"ros: {{lidar_topic: '{name}'}}\n"))


def test_ros_defaults_follow_nav2_and_the_ouster_driver():
    ros = load_config().ros
    assert ros.navigate_action == "/navigate_to_pose"
    assert ros.clear_costmap_service == "/local_costmap/clear_entirely_local_costmap"
    assert ros.lidar_reliability == "best_effort"  # the Ouster driver publishes best effort
