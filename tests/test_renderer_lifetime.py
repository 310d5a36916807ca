"""Dropping one env must not break another env's images in the same process (a renderer
freed by the garbage collector used to delete the current GL context's textures)."""

from __future__ import annotations

import gc

import gymnasium as gym
import numpy as np


def test_dropped_env_leaves_the_other_envs_images_intact() -> None:
    keep = gym.make("LangGrasp-Single-v0")
    before, _ = keep.reset(seed=2)
    dropped = gym.make("LangGrasp-Cluttered-v0")
    dropped.reset(seed=0)
    keep.reset(seed=2)  # the kept env's GL context is the current one
    del dropped
    gc.collect()
    after, _ = keep.reset(seed=2)
    np.testing.assert_array_equal(after["rgb"], before["rgb"])
    np.testing.assert_array_equal(after["depth"], before["depth"])
    keep.close()
