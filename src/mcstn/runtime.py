"""Process-wide settings that make the CPU paths faster: how the C allocator treats freed memory.

Every frame allocates and frees the same tensors: BEV canvases, conv outputs, attention
buffers. By default, glibc's malloc serves blocks above an adaptive threshold with ``mmap`` and
unmaps them when freed, and it trims the free top of its heap. The next frame then takes
page faults on fresh, zeroed pages for the same tensors. On a 2-core VM with torch 2.13
(``benchmarks/RESULTS.md``, ``benchmarks/page_faults.py``) a batch-64 forward took about 880
page faults per frame, and ``retain_freed_memory`` brought that to about 120-160.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

ENV_SWITCH = "MCSTN_RETAIN_FREED_MEMORY"  # "0" turns retain_freed_memory into a no-op

# mallopt parameters (glibc <malloc.h>)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_MMAP_THRESHOLD = 32 * 2**20  # bytes: glibc's largest; bigger blocks are still mmap-ed
_TRIM_THRESHOLD = 2**31 - 1  # bytes (an int): keep up to 2 GiB free at the heap top

_applied = False


def retain_freed_memory() -> bool:
    """Keep freed memory inside the process for reuse (glibc malloc on Linux).

    Blocks up to 32 MiB come from the heap instead of ``mmap``. Up to 2 GiB freed at the top of
    the heap stays mapped instead of going back to the kernel. So the resident memory of a
    tracking, evaluation or training process stays near its per-step peak between steps,
    instead of shrinking and page-faulting back every frame. Blocks above 32 MiB keep the
    default behaviour, so a large transient array does not stay resident.

    The command line and the benchmarks call this at start; library users call it themselves.
    ``MCSTN_RETAIN_FREED_MEMORY=0`` keeps the allocator's defaults. Returns whether the
    settings are in effect. On other C libraries (macOS, Windows, musl) it does nothing and
    returns False.
    """
    global _applied
    if _applied:
        return True
    if os.environ.get(ENV_SWITCH, "1").strip() == "0" or not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    # mallopt returns 1 on success
    threshold = mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD)
    _applied = bool(threshold) and bool(mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD))
    return _applied


__all__ = ["ENV_SWITCH", "retain_freed_memory"]
