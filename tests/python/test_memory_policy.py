"""ess.memory: freed arrays stay in the heap for reuse (each check in a fresh process, so
that the policy does not leak into the test session)."""

import json
import os
import subprocess
import sys

import pytest
from ess.memory import heap_usage

PROBE = """
import json, os, sys
import numpy as np
from ess.memory import heap_usage, keep_freed_memory
on = keep_freed_memory()
a = np.ones(50_000_000 // 8)  # 50 MB: above glibc's largest mmap threshold (32 MB)
during = heap_usage()
del a
after = heap_usage()
b = np.ones(50_000_000 // 8)  # reuses the freed block: the heap does not grow
again = heap_usage()
print(json.dumps({"on": on, "during": during, "after": after, "again": again}))
"""


def probe(env_extra: dict) -> dict:
    env = {**os.environ, **env_extra}
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                         env=env, check=True)
    return json.loads(out.stdout)


@pytest.mark.skipif(heap_usage() is None, reason="needs glibc 2.33+ (mallinfo2)")
def test_freed_arrays_stay_in_the_heap_and_are_reused():
    r = probe({"ESS_KEEP_FREED_MEMORY": "1"})
    assert r["on"] is True
    assert r["during"]["hblkhd"] < 10e6  # the 50 MB array is not an mmapped block ...
    assert r["during"]["arena"] >= 50e6  # ... it is in the heap
    assert r["after"]["arena"] >= 50e6 and r["after"]["fordblks"] >= 50e6  # kept, free
    assert abs(r["again"]["arena"] - r["after"]["arena"]) < 1e6  # reused: no growth


@pytest.mark.skipif(heap_usage() is None, reason="needs glibc 2.33+ (mallinfo2)")
def test_switched_off_by_the_environment():
    r = probe({"ESS_KEEP_FREED_MEMORY": "0"})
    assert r["on"] is False
    assert r["during"]["hblkhd"] >= 50e6  # glibc's default: a big array is its own mmap
    assert r["after"]["hblkhd"] < 10e6  # and goes back to the OS when freed


def rss_file_kb() -> int:
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("RssFile"))


def test_dropped_file_pages_leave_the_process_and_read_back_the_same(tmp_path):
    import numpy as np
    from ess.memory import drop_mapped_pages
    from ess.world.reference import map_ply, write_ply

    rng = np.random.default_rng(0)
    points = rng.uniform(-50, 50, (4_000_000, 3)).astype(np.float32)  # 64 MB of rows
    write_ply(tmp_path / "reference.ply", points, np.arange(len(points), dtype=np.int32))
    mapped, ids, _ = map_ply(tmp_path / "reference.ply")
    total = float(mapped.astype(np.float64).sum()) + float(ids.sum())  # every page resident
    before = rss_file_kb()
    assert drop_mapped_pages(mapped)
    assert before - rss_file_kb() > 50_000  # of the 64 MB
    assert float(mapped.astype(np.float64).sum()) + float(ids.sum()) == total
    assert (mapped[::997] == points[::997]).all()
    assert not drop_mapped_pages(np.zeros(3))  # no file under it: nothing to do
