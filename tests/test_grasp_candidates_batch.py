"""A scene's grasp candidates have their finger clearance cast in one batch of rays: each
answer is the one-grasp answer."""

from __future__ import annotations

from lgrasp_env.grasp_candidates import fingers_clear, fingers_clear_many, scene_candidates


def test_batched_clearance_is_the_one_by_one_clearance(cluttered_env):
    checked = clear_count = 0
    for seed in (0, 1, 2):
        cluttered_env.reset(seed=seed)
        env = cluttered_env.unwrapped
        margin = env.executor_config.opening_margin
        model, data, scene = env.scene.model, env.data, env.scene
        candidates = scene_candidates(model, data, scene, env.camera, env.depth, margin)
        bodies = {inst.instance: inst.body_id for inst in scene.instances}
        for instance, found in candidates.items():
            for candidate in found:
                alone = fingers_clear(model, data, candidate.lifted, margin, bodies[instance])
                assert candidate.clear == alone
                checked += 1
                clear_count += alone
        # Best first: clear grasps ahead of blocked ones, then by score.
        for found in candidates.values():
            keys = [(not c.clear, c.score) for c in found]
            assert keys == sorted(keys)
    assert checked > 50 and 0 < clear_count < checked  # both answers occur
    assert fingers_clear_many(model, data, [], 0.01, []).shape == (0,)
