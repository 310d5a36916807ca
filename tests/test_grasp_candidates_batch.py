"""A scene's grasp candidates have their finger clearance cast in one batch of rays (on a
scanned scene: through VisualMeshRays, thousands of rays over several cull blocks): each
answer is the one-grasp answer."""

from __future__ import annotations

import gymnasium as gym
import pytest

import lgrasp_env  # noqa: F401
from lgrasp_env.grasp_candidates import fingers_clear, fingers_clear_many, scene_candidates


@pytest.fixture(scope="module")
def scanned_cluttered():
    env = gym.make("LangGrasp-Cluttered-v1", object_set="scanned")
    yield env
    env.close()


def test_batched_clearance_is_the_one_by_one_clearance(scanned_cluttered):
    checked = clear_count = 0
    for seed in (0, 1):
        scanned_cluttered.reset(seed=seed)
        env = scanned_cluttered.unwrapped
        margin = env.executor_config.opening_margin
        model, data, scene = env.scene.model, env.data, env.scene
        assert scene.rays is not None  # the real visual meshes are seen through it
        candidates = scene_candidates(model, data, scene, env.camera, env.depth, margin)
        bodies = {inst.instance: inst.body_id for inst in scene.instances}
        for instance, found in candidates.items():
            for candidate in found:
                alone = fingers_clear(
                    model, data, candidate.lifted, margin, bodies[instance], scene.rays
                )
                assert candidate.clear == alone
                checked += 1
                clear_count += alone
        # Best first: clear grasps ahead of blocked ones, then by score.
        for found in candidates.values():
            keys = [(not c.clear, c.score) for c in found]
            assert keys == sorted(keys)
        # The env's own candidates are these.
        assert {k: [c.clear for c in v] for k, v in env.candidates.items()} == {
            k: [c.clear for c in v] for k, v in candidates.items()
        }
    # 32 rays a grasp: well over one 256-ray cull block per scene; both answers occur.
    assert checked > 100 and 0 < clear_count < checked
    assert fingers_clear_many(model, data, [], 0.01, []).shape == (0,)
