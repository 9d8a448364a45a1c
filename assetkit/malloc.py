"""glibc ``malloc`` settings for a command whose working set is large arrays made and freed per
chunk on several threads (``assetkit sample``).

- glibc serves a block from its own memory map, returned to the OS when freed, only above a
  threshold, and it raises that threshold to the size of every mapped block freed (up to
  32 MiB). After the first chunk, a recipe chunk's column arrays (1–20 MiB each) are therefore
  carved from the heaps and what they leave when freed stays resident: the peak of
  ``sample --n 100000`` was 621–634 MiB that way and 555–568 MiB with the threshold fixed at
  4 MiB. The price is page faults on every fresh map: at 10 M rows in 8 shards the lead
  measured 24 s of system time without these settings and 33 s with them (of about 190 CPU-s;
  wall 107 against 109–115 s, peak 1.0 GB against 0.66–0.76 GB).
- fixing the mmap threshold also fixes glibc's trim threshold at its default, 128 KiB: each
  time the free memory at the top of a heap exceeds that, it goes back to the OS, and the next
  block of that size faults its pages in again. A chunk's temporaries (a few hundred KiB to
  4 MiB, made and freed by the thousand) did exactly that: ``sample --n 100000`` spent 0.9–1.15 s
  of system time. With the top kept up to :data:`TRIM_KEEP` (64 MiB) per heap it spends
  0.67–0.83 s, and is 0.15–0.5 s faster (four interleaved pairs), peak memory unchanged
  (480–497 MiB with, 478–495 MiB without).
- each thread that allocates under contention gets a heap (arena) of its own, each keeping its
  freed memory; at most two arenas (glibc counts the main one: the worker threads share the
  other): 547–563 against 570–591 MiB.

Only where memory comes from changes; no value does (docs/benchmarks.md).
"""

from __future__ import annotations

M_TRIM_THRESHOLD = -1  # <malloc.h>
M_MMAP_THRESHOLD = -3
M_ARENA_MAX = -8
LARGE_BLOCK = 4 << 20  # bytes: blocks this size and larger get a map of their own
TRIM_KEEP = 64 << 20  # bytes: free memory a heap's top keeps before it goes back to the OS
ARENAS = 2


def tune_for_chunks(threshold: int = LARGE_BLOCK, arenas: int = ARENAS, keep: int = TRIM_KEEP) -> bool:
    """For the rest of the process: fix glibc's mmap threshold at ``threshold`` bytes (which
    also stops its dynamic rise), let a heap's top keep ``keep`` free bytes, and allow at most
    ``arenas`` heaps. Call it early, before the worker threads start. Returns whether all three
    were applied: False where the C library is not glibc (macOS, musl: nothing is changed) or
    where glibc refused one (the others may stand)."""
    import ctypes
    import os

    try:
        if not os.confstr("CS_GNU_LIBC_VERSION"):
            return False
        mallopt = ctypes.CDLL(None).mallopt
    except (ValueError, OSError, AttributeError):  # no such confstr name, no libc symbol
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    applied = [
        mallopt(option, int(value)) == 1
        for option, value in ((M_MMAP_THRESHOLD, threshold), (M_TRIM_THRESHOLD, keep), (M_ARENA_MAX, arenas))
    ]
    return all(applied)
