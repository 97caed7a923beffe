"""The C allocator's settings in sweep workers (glibc only; elsewhere nothing is done).

A sweep task allocates and frees arrays of one to a few hundred megabytes, many times:
finger tables, hand fields, flood and hull work arrays. By default glibc serves every
allocation above its mmap threshold (128 kB, rising to at most 32 MB) with a fresh
mapping, and returns freed memory above its trim threshold to the system at once. So
each array's pages are faulted in, and zeroed by the kernel, anew every time. On the
Model W study that is 142 million minor page faults, and 4 % of the CPU time is spent
in the kernel.

:func:`tune_allocator`, called by every sweep task (``tasks.evaluate_group_rows``),
raises the mmap threshold to glibc's maximum (32 MB), the trim threshold to 1 GiB and
the top pad (what the heap grows by beyond a request) to 256 MB,
so freed memory is reused by the next array instead of being faulted in again. On 14
Model W finger groups at the default resolution (700 pairs, one process) this cut the
page faults from 1.7-2.0 million to 0.1 million and the kernel time from 5.4-6.0 s to
0.3-0.5 s, about 5 % of the run. The peak resident memory stayed the same (500 MB),
because untouched heap pages are not resident. Results are bit for bit the same: only
where the memory comes from changes.

If the environment already sets an allocator policy (any ``MALLOC_*_`` variable, such
as the low trim threshold that Dask's nanny gives its workers on purpose, or a
``glibc.malloc`` entry of ``GLIBC_TUNABLES``), nothing is changed.
``HANDOPT_MALLOC_TUNE=0`` also turns the tuning off.
"""
from __future__ import annotations

import ctypes
import os
import sys

__all__ = ["tune_allocator"]

_M_TRIM_THRESHOLD = -1  # glibc <malloc.h>
_M_TOP_PAD = -2
_M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 32 * 2**20  # glibc's upper limit for 64-bit processes
TRIM_THRESHOLD = 2**30
TOP_PAD = 256 * 2**20

_applied: dict | None = None


def _env_policy() -> bool:
    """Does the environment set glibc's allocator (``MALLOC_*_`` or a ``glibc.malloc``
    tunable)?"""
    return (any(k.startswith("MALLOC_") and k.endswith("_") for k in os.environ)
            or "glibc.malloc." in os.environ.get("GLIBC_TUNABLES", ""))


def tune_allocator() -> dict:
    """Apply the settings once per process (they last for the process's life); returns
    what was set, ``{"mmap_threshold": 33554432, "trim_threshold": 1073741824,
    "top_pad": 268435456}`` on glibc, ``{}`` when nothing was."""
    global _applied
    if _applied is not None:
        return _applied
    _applied = applied = {}
    if os.environ.get("HANDOPT_MALLOC_TUNE", "1") == "0" or not sys.platform.startswith("linux") or _env_policy():
        return applied
    try:
        libc = ctypes.CDLL(None)  # the process's own symbols, libc's among them
        mallopt = libc.mallopt
        libc.gnu_get_libc_version  # glibc only: musl has no such settings
    except (OSError, AttributeError):
        return applied
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    for param, value, name in ((_M_MMAP_THRESHOLD, MMAP_THRESHOLD, "mmap_threshold"),
                               (_M_TRIM_THRESHOLD, TRIM_THRESHOLD, "trim_threshold"),
                               (_M_TOP_PAD, TOP_PAD, "top_pad")):
        if mallopt(param, value) == 1:
            applied[name] = value
    return applied
