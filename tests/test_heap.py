"""The allocator setting of :mod:`mocapik.heap`, seen from glibc's own counters."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

# In a fresh interpreter: where a 20 MB array comes from, and whether its memory is kept once
# freed. mallinfo2: glibc >= 2.33; hblkhd = bytes in separately mapped blocks, fordblks = free
# bytes kept in the heap.
_PROBE = """
import ctypes, sys
import numpy as np
from mocapik.heap import reuse_freed_memory
class Info(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena ordblks smblks hblks hblkhd usmblks "
                                               "fsmblks uordblks fordblks keepcost").split()]
libc = ctypes.CDLL(None)
libc.mallinfo2.restype = Info
tuned = reuse_freed_memory() if sys.argv[1] == "tune" else None
before = libc.mallinfo2()
a = np.ones(20 * 2**20 // 8)
mapped = libc.mallinfo2().hblkhd - before.hblkhd
del a
print(tuned, mapped, libc.mallinfo2().fordblks)
"""


def _probe(mode: str, **env: str) -> tuple[str, int, int]:
    clean = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    out = subprocess.run([sys.executable, "-c", _PROBE, mode], env={**clean, **env},
                         capture_output=True, text=True, check=True).stdout.split()  # fmt: skip
    return out[0], int(out[1]), int(out[2])


@pytest.fixture(autouse=True)
def _glibc() -> None:
    if not sys.platform.startswith("linux"):
        pytest.skip("glibc only")
    import ctypes

    if not hasattr(ctypes.CDLL(None), "mallinfo2"):
        pytest.skip("glibc older than 2.33 (no mallinfo2)")


def test_arrays_of_a_few_mb_stay_on_the_heap_and_are_kept_once_freed() -> None:
    tuned, mapped, free = _probe("tune")
    assert tuned == "True"
    assert mapped == 0  # from the heap, not a mapping of its own
    assert free >= 20 * 2**20  # kept for the next array, not handed back


def test_glibc_default_maps_them_separately() -> None:  # what the setting changes
    _, mapped, free = _probe("default")
    assert mapped >= 20 * 2**20
    assert free < 20 * 2**20


def test_a_users_own_setting_is_left_alone() -> None:
    tuned, mapped, _ = _probe("tune", MALLOC_TRIM_THRESHOLD_="131072")
    assert tuned == "False"
    assert mapped >= 20 * 2**20
