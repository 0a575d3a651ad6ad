"""How this process's C allocator (glibc malloc) hands memory back to the system.

By default glibc gives freed memory back at once: every numpy array above a threshold is
mapped and unmapped by itself, and the top of the heap is trimmed as soon as 128 KiB there are
free (glibc raises both limits as it sees large frees, one process at a time). The pipeline
makes and drops many arrays of a few MB, so the same memory is returned and faulted in
again (the kernel zeroes each page). :func:`reuse_freed_memory` keeps arrays of up to 32 MiB
on the heap and up to 64 MiB of free memory at its top. Measured, 10 subjects, before and
after: 1 worker 99-121 and 73-76 thousand page faults; 2 workers (each forked process starts
over) 237-267 and 154-158 thousand, system time 1.36-1.58 and 1.13-1.39 s. 100 subjects, 2
workers: 1.41 and 0.44 million faults, system time 13.0 and 11.4 s, peak memory 1,831 and
1,835 MB (``bench/scale.py`` keeps the figure: ``peak_rss_mb_100``).

Worker processes forked afterwards inherit the setting. Dask workers start their own
processes and do not (README, "On a Dask cluster").
"""

from __future__ import annotations

import ctypes
import os
import sys

MMAP_THRESHOLD_BYTES = 32 * 2**20  # glibc's largest allowed value on 64-bit systems
TRIM_THRESHOLD_BYTES = 64 * 2**20

_M_TRIM_THRESHOLD = -1  # mallopt parameters, from glibc's malloc.h
_M_MMAP_THRESHOLD = -3


def reuse_freed_memory() -> bool:
    """Make glibc keep freed memory for reuse (see the module docstring); True if it was set.

    Nothing is changed (False) on other C libraries, or when the user tunes malloc through
    the environment (any ``MALLOC_..._`` variable, such as ``MALLOC_TRIM_THRESHOLD_``, or a
    malloc entry of ``GLIBC_TUNABLES``): their setting wins. Results do not depend on it, only
    time and memory.
    """
    if any(name.startswith("MALLOC_") and name.endswith("_") for name in os.environ):
        return False
    if "glibc.malloc." in os.environ.get("GLIBC_TUNABLES", ""):
        return False
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt  # the C library this process already has
    except (OSError, AttributeError):  # a C library without mallopt
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    # mallopt returns 1 on success (musl's stub returns 0)
    if mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) != 1:
        return False
    return bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES) == 1)
