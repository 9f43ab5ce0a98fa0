"""Property-based tests of the config loader (ess.config.load_config): corrupted user files
and command-line overrides give a Config or one clean InputError naming the file (or the
command line) and the key."""

from __future__ import annotations

import pytest
import yaml
from ess.config import SECTIONS, Config, config_to_dict, load_config
from fuzzing import (
    any_input,
    check_cli_error,
    check_input_error,
    corrupt_document,
    fuzz_settings,
    nasty_text,
    run_main,
    yaml_values,
)
from hypothesis import given
from hypothesis import strategies as st

# The config a mission folder holds (every key, as save_config writes it) and a short file of
# the kind a user writes (sections, a preset and the shorthand).
FULL = config_to_dict(load_config())
SHORT = ("planner:\n  sps: 25\n  dims: 2\nrobot: {speed_m_s: 0.5}\n"
         "tls: {preset: BLK360-0.11, angular_step_deg: 0.2}\nlidar: BLK360-0.03\n")
KEYS = [f"{s}.{k}" for s, keys in FULL.items() for k in keys] + list(SECTIONS)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz_config")


def check_loads(path=None, overrides=None) -> None:
    try:
        config = load_config(path, overrides)
    except Exception as err:  # noqa: BLE001 - the property is about every exception
        check_input_error(err, *([path] if path is not None else []), "command line")
        return
    assert isinstance(config, Config)


def test_the_seeds_are_valid(folder):
    (folder / "full.yaml").write_text(yaml.safe_dump(FULL, sort_keys=False))
    assert load_config(folder / "full.yaml") == load_config()
    (folder / "short.yaml").write_text(SHORT)
    assert load_config(folder / "short.yaml").planner.sps == 25


@fuzz_settings(40)
@given(data=st.one_of(any_input(yaml.safe_dump(FULL, sort_keys=False).encode(), sep=":"),
                      any_input(SHORT.encode(), sep=":")))
def test_corrupt_config_text(folder, data):
    (folder / "fuzz.yaml").write_bytes(data)
    check_loads(folder / "fuzz.yaml")


@fuzz_settings(50)
@given(doc=st.one_of(corrupt_document(FULL, keys=("sps", "preset", "angular_step_deg", 1)),
                     corrupt_document(yaml.safe_load(SHORT), keys=("tls", "preset", "zz"))))
def test_corrupt_config_values(folder, doc):
    (folder / "fuzz.yaml").write_text(yaml.safe_dump(doc, allow_unicode=True), encoding="utf-8")
    check_loads(folder / "fuzz.yaml")


@fuzz_settings(30)
@given(overrides=st.dictionaries(st.one_of(st.sampled_from(KEYS), nasty_text),
                                 st.one_of(yaml_values, nasty_text), max_size=3))
def test_corrupt_overrides(overrides):
    """Command-line overrides (strings are read as YAML) are checked like a file."""
    check_loads(None, overrides)


def test_cli_reports_a_corrupt_config_in_one_line(tmp_path, capsys):
    """`ess plan --config BAD`: exit status 2, one line naming the file, no traceback."""
    for name, text in (("huge.yaml", "planner: {sps: " + "9" * 400 + "}\n"),
                       ("latin1.yaml", "planner: {first: b\xe9st}\n"),
                       ("nul.yaml", "planner:\x00 {sps: 3}\n")):
        (tmp_path / name).write_bytes(text.encode("latin-1"))
        result = run_main(capsys, "plan", tmp_path / "absent_prior", "-o", tmp_path / "plan",
                         "--config", tmp_path / name)
        check_cli_error(result, tmp_path / name)
    assert not (tmp_path / "plan").exists()
