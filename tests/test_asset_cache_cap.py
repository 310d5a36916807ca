"""Per-episode builders bound MuJoCo's process-wide asset cache, which otherwise grows with
every distinct object a long run draws (~0.24 MB each, up to MuJoCo's 500 MB default), at a
capacity that holds nine in ten objects of a 1,000-object procedural pool."""

from __future__ import annotations

import mujoco
import pytest

from lgrasp_env.objects.object_set import load_object_set
from lgrasp_env.scene.arena_config import ArenaConfig
from lgrasp_env.scene.scene_builder import PER_EPISODE_ASSET_CACHE_BYTES, SceneBuilder


@pytest.fixture
def cache_capacity():
    cache = mujoco.mj_getCache()
    before = mujoco.mj_getCacheCapacity(cache)
    yield cache
    mujoco.mj_setCacheCapacity(cache, before)


def test_per_episode_builder_lowers_the_cache_capacity(cache_capacity):
    mujoco.mj_setCacheCapacity(cache_capacity, 500 * 2**20)  # MuJoCo's default
    primitives = load_object_set("primitives").objects
    SceneBuilder(ArenaConfig(), primitives, compile_per_episode=False)
    assert mujoco.mj_getCacheCapacity(cache_capacity) == 500 * 2**20  # shared: untouched
    SceneBuilder(ArenaConfig(), primitives, compile_per_episode=True)
    assert mujoco.mj_getCacheCapacity(cache_capacity) == PER_EPISODE_ASSET_CACHE_BYTES
    assert mujoco.mj_getCacheSize(cache_capacity) <= PER_EPISODE_ASSET_CACHE_BYTES


def test_a_lower_capacity_set_by_the_user_is_kept(cache_capacity):
    mujoco.mj_setCacheCapacity(cache_capacity, 16 * 2**20)
    SceneBuilder(ArenaConfig(), load_object_set("primitives").objects, compile_per_episode=True)
    assert mujoco.mj_getCacheCapacity(cache_capacity) == 16 * 2**20


def test_the_cap_holds_most_of_a_thousand_object_pool(cache_capacity):
    pool = load_object_set("procedural", pool_size=1000)
    # Built (or read back) before measuring: a first build also compiles the grasp-validation
    # scenes, whose assets would count here on a machine with an empty asset cache.
    assert pool.materialize is not None
    for obj in pool.objects[:25]:
        pool.materialize(obj)
    builder = SceneBuilder(ArenaConfig(), pool.objects, pool.materialize, True)
    mujoco.mj_setCacheCapacity(cache_capacity, 2**32)  # nothing refused while measuring
    mujoco.mj_clearCache(cache_capacity)
    builder.activate(pool.objects[:1], None)  # robot + arena (+ one object)
    base = mujoco.mj_getCacheSize(cache_capacity)
    sample = pool.objects[1:25]
    for start in range(0, len(sample), 6):
        builder.activate(sample[start : start + 6], None)
    per_object = (mujoco.mj_getCacheSize(cache_capacity) - base) / len(sample)
    assert 0.1 * 2**20 < per_object < 0.4 * 2**20  # the processed hull and visual mesh, texture
    assert base + 900 * per_object <= PER_EPISODE_ASSET_CACHE_BYTES  # measured: ~960 fit
