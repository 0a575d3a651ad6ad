"""The allocator setting of :mod:`mocapik.heap`, seen from glibc's own counters."""

from __future__ import annotations

import os
import subprocess
import sys

# In a fresh interpreter: where a 20 MB array comes from, and whether its memory is kept once
# freed. glibc's mallinfo2 (>= 2.33; mallinfo's int fields before it, enough for these sizes):
# hblkhd = bytes in separately mapped blocks, fordblks = free bytes kept in the heap.
_PROBE = """
import ctypes, sys
import numpy as np
from mocapik.heap import reuse_freed_memory
libc = ctypes.CDLL(None)
info = libc.mallinfo2 if hasattr(libc, "mallinfo2") else libc.mallinfo
field = ctypes.c_size_t if hasattr(libc, "mallinfo2") else ctypes.c_int
class Info(ctypes.Structure):
    _fields_ = [(n, field) for n in ("arena ordblks smblks hblks hblkhd usmblks "
                                     "fsmblks uordblks fordblks keepcost").split()]
info.restype = Info
tuned = reuse_freed_memory() if sys.argv[1] == "tune" else None
before = info()
a = np.ones(20 * 2**20 // 8)
mapped = info().hblkhd - before.hblkhd
del a
print(tuned, mapped, info().fordblks)
"""


def _glibc() -> bool:
    try:
        return os.confstr("CS_GNU_LIBC_VERSION") is not None
    except (AttributeError, ValueError, OSError):  # Windows; a C library without the name
        return False


GLIBC = sys.platform.startswith("linux") and _glibc()


def _probe(mode: str, **env: str) -> tuple[str, int, int]:
    clean = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    out = subprocess.run([sys.executable, "-c", _PROBE, mode], env={**clean, **env},
                         capture_output=True, text=True, check=True).stdout.split()  # fmt: skip
    return out[0], int(out[1]), int(out[2])


def test_other_c_libraries_are_left_alone() -> None:
    if not GLIBC:  # musl, macOS, Windows: nothing to set
        from mocapik.heap import reuse_freed_memory

        assert reuse_freed_memory() is False
        return
    assert _probe("tune")[0] == "True"


def test_arrays_of_a_few_mb_stay_on_the_heap_and_are_kept_once_freed() -> None:
    if not GLIBC:
        return  # test_other_c_libraries_are_left_alone covers it
    tuned, mapped, free = _probe("tune")
    assert tuned == "True"
    assert mapped == 0  # from the heap, not a mapping of its own
    assert free >= 20 * 2**20  # kept for the next array, not handed back


def test_glibc_default_maps_them_separately() -> None:  # what the setting changes
    if not GLIBC:
        return  # test_other_c_libraries_are_left_alone covers it
    _, mapped, free = _probe("default")
    assert mapped >= 20 * 2**20
    assert free < 20 * 2**20


def test_a_users_own_setting_is_left_alone() -> None:
    if not GLIBC:
        return  # test_other_c_libraries_are_left_alone covers it
    tuned, mapped, _ = _probe("tune", MALLOC_TRIM_THRESHOLD_="131072")
    assert tuned == "False"
    assert mapped >= 20 * 2**20
