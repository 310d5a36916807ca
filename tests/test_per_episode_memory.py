"""A per-episode builder keeps no compiled spec and keeps glibc's malloc to one heap, so the
memory each reset's compile frees is reused by the next instead of held per thread."""

from __future__ import annotations

import os
import subprocess
import sys

from lgrasp_env.objects.object_set import load_object_set
from lgrasp_env.scene.arena_config import ArenaConfig
from lgrasp_env.scene.one_time_compile import limit_malloc_arenas
from lgrasp_env.scene.scene_builder import SceneBuilder


def test_per_episode_builder_keeps_no_compiled_spec():
    pool = load_object_set("primitives").objects
    builder = SceneBuilder(ArenaConfig(), pool, compile_per_episode=True)
    assert builder.spec is None
    scene = builder.activate(pool[:3], None)
    assert builder.spec is None  # the episode's spec (~30 MB of mesh copies) is freed
    assert scene.model is builder.model and len(scene.instances) == 3


# Counts glibc's heaps (malloc_info's <heap nr=...>) after a builder's compiles, which run
# MuJoCo's mesh threads: each thread that allocates gets a heap of its own unless capped.
HEAPS_AFTER_COMPILES = """
import ctypes, os, re, tempfile
from lgrasp_env.objects.object_set import load_object_set
from lgrasp_env.scene.arena_config import ArenaConfig
from lgrasp_env.scene.scene_builder import SceneBuilder

pool = load_object_set("procedural", pool_size=20)
builder = SceneBuilder(ArenaConfig(), pool.objects, pool.materialize, True)
for start in range(0, 12, 4):
    builder.activate(pool.objects[start : start + 4], None)
libc = ctypes.CDLL("libc.so.6")
libc.fopen.restype = ctypes.c_void_p
libc.fopen.argtypes = [ctypes.c_char_p, ctypes.c_char_p]
libc.malloc_info.argtypes = [ctypes.c_int, ctypes.c_void_p]
libc.fclose.argtypes = [ctypes.c_void_p]
path = tempfile.mktemp()
stream = libc.fopen(path.encode(), b"w")
libc.malloc_info(0, stream)
libc.fclose(stream)
print(len(re.findall('<heap nr=', open(path).read())))
os.remove(path)
"""


def _heaps_after_compiles(environ: dict[str, str]) -> int:
    out = subprocess.run(
        [sys.executable, "-c", HEAPS_AFTER_COMPILES],
        capture_output=True,
        text=True,
        check=True,
        env=environ,
    )
    return int(out.stdout.strip().splitlines()[-1])


def test_per_episode_compiles_share_one_heap():
    environ = {k: v for k, v in os.environ.items() if k != "MALLOC_ARENA_MAX"}
    assert _heaps_after_compiles(environ) == 1
    # The user's own setting stands (and shows the threads' heaps the cap removes).
    assert _heaps_after_compiles({**environ, "MALLOC_ARENA_MAX": "8"}) > 1


def test_the_users_arena_setting_is_kept(monkeypatch):
    monkeypatch.setenv("MALLOC_ARENA_MAX", "4")
    assert limit_malloc_arenas() is False
