"""Property-based tests of `.bt`/`.ot` loading (ess.maps.OccupancyMap.read, the C++ reader in
cpp/src/occupancy_map.cpp): damaged OctoMap files give a map or one clean InputError naming
the file, never a crash of the core (each read runs in a forked child) or a hang."""

from __future__ import annotations

import re

import numpy as np
import pytest
from ess.maps import OccupancyMap
from fuzzing import (
    check_cli_error,
    check_input_error,
    corrupt_bytes,
    fuzz_settings,
    in_child,
    run_cli,
)
from hypothesis import given
from hypothesis import strategies as st

HEADER_KEYS = ["id", "size", "res", "data", "#"]


def small_map() -> OccupancyMap:
    """Free, occupied and pruned nodes: a cloud inserted from an origin, and a solid block."""
    m = OccupancyMap(0.2)
    rng = np.random.default_rng(5)
    m.insert_point_cloud(rng.uniform(-2, 2, (60, 3)), [0.0, 0.0, 0.0])
    block = np.stack(np.meshgrid(*[np.arange(1.05, 1.85, 0.2)] * 3), -1).reshape(-1, 3)
    m.set_occupied(block)
    return m


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz_maps")
    m = small_map()
    out = {}
    for ext in ("bt", "ot"):
        m.write(folder / f"seed.{ext}")
        out[ext] = (folder / f"seed.{ext}").read_bytes()
    return folder, out


def read_in_child(path) -> tuple[float, int]:
    """(resolution, leaves) of the map read in a forked child. Only serial code runs there:
    OpenMP's thread pool, once used by the parent, deadlocks a forked child."""
    def read():
        m = OccupancyMap.read(path)
        return m.resolution, m.num_leaf_nodes()

    return in_child(read)


def check_reads(path) -> None:
    try:
        resolution, leaves = read_in_child(path)
    except AssertionError:
        raise
    except Exception as err:  # noqa: BLE001 - the property is about every exception
        check_input_error(err, path)
        return
    assert resolution > 0 and np.isfinite(resolution) and leaves >= 0
    m = OccupancyMap.read(path)  # safe now: the child read the same bytes
    lo, hi = m.bounds()
    assert leaves == 0 or np.all(lo <= hi)
    assert np.isfinite(m.occupied_centers()).all()


def test_the_seeds_are_valid(seeds):
    folder, data = seeds
    for ext in data:
        resolution, leaves = read_in_child(folder / f"seed.{ext}")
        m = OccupancyMap.read(folder / f"seed.{ext}")
        assert resolution == pytest.approx(0.2) and leaves == m.num_leaf_nodes() > 50
        assert len(m.occupied_centers()) >= 64


@st.composite
def corrupt_header(draw, data: bytes) -> bytes:
    """A header line of the file replaced: another value, or a line of another key."""
    end = data.index(b"data\n") + 5
    lines = data[:end].split(b"\n")
    i = draw(st.integers(1, len(lines) - 2))
    key = draw(st.sampled_from(HEADER_KEYS))
    value = draw(st.one_of(st.sampled_from(["0", "-1", "nan", "inf", "1e-320", "1e400",
                                            "4294967295", "4294967296", "-4294967295",
                                            "99999999999999999999", "0.2", "OcTree",
                                            "ColorOcTree", "CountingOcTree", "1", ""]),
                           st.integers(-2**40, 2**40).map(str)))
    lines[i] = f"{key} {value}".encode()
    return b"\n".join(lines) + data[end:]


@fuzz_settings(80)
@given(ext=st.sampled_from(["bt", "ot"]), data=st.data())
def test_corrupt_files(seeds, ext, data):
    """Byte flips, cuts, deletions, insertions anywhere; header lines changed; the node
    data replaced by random bytes (0xFF: every child an inner node, which overflowed the
    stack of OctoMap's recursive reader)."""
    folder, good = seeds
    seed = good[ext]
    body = seed.index(b"data\n") + 5
    bad = data.draw(st.one_of(
        corrupt_bytes(seed), corrupt_header(seed),
        st.binary(max_size=4096).map(lambda b: seed[:body] + b),
        st.integers(1, 200_000).map(lambda n: seed[:body] + b"\xff" * n),
        st.binary(max_size=256)))
    path = folder / f"fuzz.{ext}"
    path.write_bytes(bad)
    check_reads(path)


def test_real_map_damaged(seeds, real_map):
    """geb079.bt (0.5 M nodes) cut at a few offsets and with flipped bytes: refused cleanly."""
    src = real_map("geb079.bt").read_bytes()
    folder, _ = seeds
    path = folder / "geb.bt"
    rng = np.random.default_rng(0)
    for k in range(6):
        data = bytearray(src)
        if k < 3:
            data = data[: int(len(data) * (k + 1) / 4)]
        else:
            for i in rng.integers(200, len(data), 20):
                data[i] ^= 0xFF
        path.write_bytes(bytes(data))
        check_reads(path)


def test_cli_reports_a_corrupt_map_in_one_line(seeds, tmp_path):
    """`ess map info`: a stack-overflowing body and a cut file end in exit status 2 and one
    line naming the file (the first crashed the process before)."""
    _, good = seeds
    body = good["bt"].index(b"data\n") + 5
    cases = {"ff.bt": good["bt"][:body] + b"\xff" * 200_000,
             "cut.ot": good["ot"][: len(good["ot"]) // 2]}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        result = run_cli("map", "info", tmp_path / name)
        check_cli_error(result, tmp_path / name)
        assert re.search(r"truncated|corrupt", result.stderr), result.stderr
