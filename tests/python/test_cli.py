import subprocess
import sys

import pytest
from ess import __version__, _core
from ess.cli import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "ess.cli", *args], capture_output=True, text=True)


def test_version_names_the_libraries():
    r = run("--version")
    assert r.returncode == 0
    assert __version__ in r.stdout
    assert f"OctoMap {_core.octomap_version}" in r.stdout and "PCL 1." in r.stdout


def test_map_info_on_real_map(real_map, capsys):
    assert main(["map", "info", str(real_map("geb079.bt"))]) == 0
    out = capsys.readouterr().out
    assert "resolution 0.08 m" in out and "185,673 occupied" in out


TRUNCATED = b"# Octomap OcTree binary file\nid OcTree\nres 0.1\ndata\n\x01"


@pytest.mark.parametrize("content", [b"", TRUNCATED])
def test_corrupt_map_is_one_line_and_status_2(tmp_path, content):
    bad = tmp_path / "corrupt.bt"
    bad.write_bytes(content)
    r = run("map", "info", str(bad))
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "corrupt.bt" in r.stderr
    assert "Traceback" not in r.stderr
