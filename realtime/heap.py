"""Keep freed memory in the process between solves instead of handing it back each time.

A solve allocates tens of megabytes of per-frame arrays and frees them when it is done.
glibc's malloc sends large blocks to ``mmap`` below a threshold it tunes itself, and it
gives the top of its heap back to the system whenever more than twice that threshold lies
free there. Whether a solve's arrays land under that line depends on what the process
allocated before, so the same solve may page-fault all of its memory in again on every
call: the grid ground stage of 100 vehicles x 300 frames took 1,900 page faults a call,
about 7 of its 44 ms, in one process and none in another. :func:`keep_freed_memory`
fixes both thresholds, so memory a solve freed is there for the next. The entry point
calls it; a process that imports the package as a library keeps its own settings.
"""

from __future__ import annotations

import ctypes
import os
import sys

M_TRIM_THRESHOLD = -1  # mallopt parameters (malloc.h)
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 32 << 20  # glibc's ceiling on 64-bit: larger blocks are mapped
TRIM_THRESHOLD = 256 << 20  # free memory kept at the heap's top before it is given back
# Settings of the user's own (environment) win over ours.
USER_SETTINGS = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "GLIBC_TUNABLES")


def keep_freed_memory() -> bool:
    """Fix glibc malloc's mmap and trim thresholds (see the module docstring); True when
    set, False on another C library or where the environment sets them already."""
    if not sys.platform.startswith("linux") or any(os.environ.get(n) for n in USER_SETTINGS):
        return False
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    if not hasattr(libc, "gnu_get_libc_version"):  # musl's mallopt does nothing
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)) \
        and bool(mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD))
