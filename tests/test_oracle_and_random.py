"""The oracle picks up what it is told to; the random policy almost never does."""

from __future__ import annotations

import pytest

from lgrasp_env.envs.grasp_verdict import FAILURE_REASONS
from policies.oracle_policy import OraclePolicy
from policies.random_policy import RandomPolicy


def _run(env, policy, seed):
    obs, info = env.reset(seed=seed)
    policy.reset(env)
    _, reward, terminated, truncated, step_info = env.step(policy.act(obs))
    assert terminated and not truncated
    return info, step_info


# Seed 0 is the one Single failure in seeds 0-99 (a small capsule slips); see the README.
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_oracle_succeeds_single(single_env, seed):
    info, step = _run(single_env, OraclePolicy(), seed)
    assert step["success"], step
    assert step["failure_reason"] is None
    assert step["lifted_object"] == info["target"]
    assert step["target_rise"] >= 0.10


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_oracle_succeeds_cluttered(cluttered_env, seed):
    info, step = _run(cluttered_env, OraclePolicy(), seed)
    assert step["success"], step
    assert step["target"] == info["target"]


def test_random_fails_with_a_reason(cluttered_env):
    outcomes = [_run(cluttered_env, RandomPolicy(), seed)[1] for seed in range(4)]
    assert sum(o["success"] for o in outcomes) <= 1
    for outcome in outcomes:
        if not outcome["success"]:
            assert outcome["failure_reason"] in FAILURE_REASONS


def test_grasping_another_object_is_wrong_object(cluttered_env):
    """Aim the oracle's grasp at a non-target object: the verdict must say so."""
    for seed in range(20):
        obs, info = cluttered_env.reset(seed=seed)
        env = cluttered_env.unwrapped
        others = [
            name
            for name, candidates in env.candidates.items()
            if name != env.target_instance and candidates and candidates[0].clear
        ]
        if others:
            break
    else:
        pytest.skip("no scene with a clear non-target grasp")
    action = env.grasp_candidates(others[0])[0].rectangle.to_action()
    _, _, _, _, step = cluttered_env.step(action)
    assert not step["success"]
    assert step["failure_reason"] == "wrong_object"
    assert step["lifted_object"] == env.scene.instance(others[0]).model.id


def test_empty_table_grasp_is_missed(single_env):
    obs, info = single_env.reset(seed=4)
    env = single_env.unwrapped
    target = env.grasp_candidates()[0].rectangle
    # Same grasp, moved 60 px away from the object (still on the table).
    x = target.x + 60 if target.x < 112 else target.x - 60
    _, _, _, _, step = single_env.step([x, target.y, target.angle, target.width, target.height])
    assert step["failure_reason"] == "missed"
