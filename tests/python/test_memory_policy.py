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
