"""``slipped`` says which kind it is: a target dropped, or one still up but not held between
both fingers (a capsule pressed against the palm by one finger)."""

from __future__ import annotations

import gymnasium as gym

import lgrasp_env  # noqa: F401
from lgrasp_env.envs.grasp_verdict import _slip_detail
from policies.oracle_policy import OraclePolicy


def test_slip_detail_tells_dropped_from_not_between_the_fingers():
    assert _slip_detail(0.02, (True, True)).startswith("held after closing, then lost")
    assert "0.020 m of 0.1 m" in _slip_detail(0.02, (True, True))
    assert _slip_detail(0.23, (True, False)).endswith("touched the left finger only")
    assert _slip_detail(0.23, (False, True)).endswith("touched the right finger only")
    assert _slip_detail(0.23, (False, False)).endswith("touched neither finger")


def test_a_capsule_lifted_against_the_palm_is_slipped_with_its_detail():
    # Single-v1 seed 2: the oracle's grasp of a small capsule near the robot lifts it 0.23 m
    # pressed against the gripper base by the left finger (the right one's pad is clear).
    env = gym.make("LangGrasp-Single-v1")
    try:
        obs, _ = env.reset(seed=2)
        policy = OraclePolicy()
        policy.reset(env)
        _, reward, _, _, info = env.step(policy.act(obs))
    finally:
        env.close()
    assert reward == 0.0 and info["failure_reason"] == "slipped"
    assert info["target_rise"] > 0.10 and info["lifted_object"] == info["target"]
    assert info["failure_detail"].endswith("finger only"), info["failure_detail"]
