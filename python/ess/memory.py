"""The process's allocator policy: freed memory is kept for reuse, not handed back to the OS.

A mission allocates and frees arrays of tens to hundreds of MB all the time (the models'
snapshots, every LiDAR cloud, every TLS scan). glibc serves each such array with a fresh
mmap and unmaps it when freed, so the next one is faulted in page by page again; on a
virtual machine that hands freed pages back to its host (free page reporting, ballooning)
those faults cost some 10 µs a page: a fresh 240 MB array took 3 s on the 2-core machine,
the same array reused 0.04 s. With glibc's mmap path off and its heap never trimmed, freed
blocks are reused from the heap: the resident size stays at the mission's peak, which it
reaches anyway, instead of falling back between peaks.

`ess` calls keep_freed_memory() once at start; ESS_KEEP_FREED_MEMORY=0 turns it off.

Memory-mapped files are the other part of the resident size: drop_mapped_pages() unmaps a
file's pages from the process once a step is done with them (the reference cloud after a
TLS scan); they stay in the page cache, so the next read maps them again cheaply.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import mmap
import os
import sys

M_TRIM_THRESHOLD, M_MMAP_MAX = -1, -4  # glibc's mallopt parameters (malloc.h)
_NEVER_TRIM = 2**31 - 1  # the largest int: free memory at the heap's top stays mapped


def _libc():
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    except OSError:
        return None
    return libc if hasattr(libc, "mallopt") else None  # glibc, not musl


def keep_freed_memory() -> bool:
    """Makes glibc keep freed memory in the process heap for reuse (see the module doc).
    Returns whether the policy is in force: False off glibc or when ESS_KEEP_FREED_MEMORY=0."""
    if os.environ.get("ESS_KEEP_FREED_MEMORY", "1") == "0":
        return False
    libc = _libc()
    if libc is None:
        return False
    libc.mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    return bool(libc.mallopt(M_MMAP_MAX, 0)) and bool(libc.mallopt(M_TRIM_THRESHOLD,
                                                                    _NEVER_TRIM))


class _MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in (
        "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks",
        "fordblks", "keepcost")]


def heap_usage() -> dict[str, int] | None:
    """glibc's mallinfo2: bytes in the heap (`arena`), in mmapped blocks (`hblkhd`), in use
    (`uordblks`) and free for reuse (`fordblks`); None off glibc 2.33+."""
    libc = _libc()
    if libc is None or not hasattr(libc, "mallinfo2"):
        return None
    libc.mallinfo2.restype = _MallInfo2
    info = libc.mallinfo2()
    return {k: int(getattr(info, k)) for k in ("arena", "hblkhd", "uordblks", "fordblks")}


def drop_mapped_pages(array) -> bool:
    """Drops the resident pages of the read-only file mapping under `array` (an np.memmap or
    a view of one) from this process (madvise MADV_DONTNEED: the file's pages stay in the
    page cache, and reading the array again maps them back). False when there is none."""
    while array is not None:
        mapped = getattr(array, "_mmap", None)
        if isinstance(mapped, mmap.mmap):
            mapped.madvise(mmap.MADV_DONTNEED)
            return True
        array = getattr(array, "base", None)
    return False
