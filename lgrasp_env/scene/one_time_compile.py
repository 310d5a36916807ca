"""Compiling a model that is compiled once: no asset-cache copies, freed heap given back.

MuJoCo keeps every decoded mesh and texture of a compile in a process-wide asset cache (up
to 512 MB by default) so that recompiling the same assets is fast; the per-episode builders
rely on it. A model compiled once (robot + arena + a whole scanned set: 23 textures of
1024², 800k mesh vertices) gains nothing from it and would hold ~190 MB of copies. The
compile's temporaries (the spec's own decoded assets, parsed OBJ files) are freed to glibc's
heap, which keeps them resident unless asked to return them.

Per-episode compiles churn the heap instead (every reset frees one model and its spec and
builds the next); ``limit_malloc_arenas`` keeps that churn in one heap.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
from collections.abc import Callable
from functools import lru_cache

M_ARENA_MAX = -8  # glibc's mallopt parameter number


def compile_without_asset_cache(spec):
    """``spec.compile()`` with MuJoCo's asset cache off for its duration (a ``mujoco.MjModel``)."""
    import mujoco

    cache = mujoco.mj_getCache()
    capacity = mujoco.mj_getCacheCapacity(cache)
    mujoco.mj_setCacheCapacity(cache, 0)
    try:
        return spec.compile()
    finally:
        mujoco.mj_setCacheCapacity(cache, capacity)


def release_free_heap() -> bool:
    """Return the heap's free pages to the OS (glibc ``malloc_trim``); False where there is
    no glibc."""
    trim = _libc_function("malloc_trim")
    if trim is None:
        return False
    trim(0)
    return True


def limit_malloc_arenas(arenas: int = 1) -> bool:
    """Let glibc's malloc use at most ``arenas`` heaps from now on (``mallopt(M_ARENA_MAX)``);
    False where there is no glibc or ``MALLOC_ARENA_MAX`` is set (the user's choice stands).

    MuJoCo's compile threads and Mesa's render threads each get a heap of their own, and the
    memory a per-episode compile frees in one is not reused by the others: measured, one
    Cluttered env over 60 resets of a 1,000-object pool ends at 607-625 MB resident with one
    heap against 668-717 MB, for at most ~3 ms more CPU a compile (README, issue #12). It is
    process-wide, so only per-episode builders call it.
    """
    if "MALLOC_ARENA_MAX" in os.environ:
        return False
    mallopt = _libc_function("mallopt")
    return mallopt is not None and mallopt(M_ARENA_MAX, arenas) == 1


@lru_cache(maxsize=4)
def _libc_function(function: str) -> Callable[..., int] | None:
    name = ctypes.util.find_library("c")
    try:
        return getattr(ctypes.CDLL(name), function) if name else None
    except (OSError, AttributeError):
        return None
