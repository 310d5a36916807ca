"""What each env version is: -v1 is -v0 with the packed layout, seeded and deterministic."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import lgrasp_env
from policies.oracle_policy import OraclePolicy


def _episode(env, seed: int):
    obs, info = env.reset(seed=seed)
    policy = OraclePolicy()
    policy.reset(env)
    _, reward, _, _, step = env.step(policy.act(obs))
    return obs, info, reward, step


def _same(a, b) -> None:
    obs_a, info_a, reward_a, step_a = a
    obs_b, info_b, reward_b, step_b = b
    for key in ("rgb", "depth"):
        assert np.array_equal(obs_a[key], obs_b[key]), key
    assert obs_a["instruction"] == obs_b["instruction"]
    assert info_a["objects"] == info_b["objects"]
    assert reward_a == reward_b
    for key in ("success", "failure_reason", "lifted_object", "executed_pose", "target_rise"):
        assert step_a[key] == step_b[key], key


def test_every_id_is_registered_with_its_version_history():
    for env_id in lgrasp_env.ENV_IDS:
        spec = gym.spec(env_id)
        assert spec.version is not None
        env = gym.make(env_id)
        assert f"* v{spec.version}:" in type(env.unwrapped).__doc__
        env.close()
    assert {gym.spec(i).kwargs.get("layout", "sparse") for i in lgrasp_env.ENV_IDS} == {
        "sparse",
        "packed",
    }


@pytest.mark.parametrize("name", ["Single", "Cluttered"])
def test_v1_is_v0_with_the_packed_layout(name):
    v1 = gym.make(f"LangGrasp-{name}-v1")
    v0_packed = gym.make(f"LangGrasp-{name}-v0", layout="packed")
    v1_sparse = gym.make(f"LangGrasp-{name}-v1", layout="sparse")  # a user's kwargs win
    try:
        assert v1.unwrapped.layout == "packed" and v1_sparse.unwrapped.layout == "sparse"
        first = _episode(v1, 4)
        _same(first, _episode(v0_packed, 4))
        _same(first, _episode(v1, 4))  # same seed, same episode
        if name == "Cluttered":  # hull footprints draw other positions than bounding discs
            _, info_sparse = v1_sparse.reset(seed=4)
            assert info_sparse["objects"] != first[1]["objects"]
    finally:
        for env in (v1, v0_packed, v1_sparse):
            env.close()


def test_making_a_v0_id_prints_no_out_of_date_warning():
    """-v0 stays the published version: Gymnasium's "out of date" note is silenced for it."""
    import subprocess
    import sys

    code = "import gymnasium as gym, lgrasp_env\ngym.make('LangGrasp-Cluttered-v0').close()\n"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "out of date" not in out.stderr, out.stderr
