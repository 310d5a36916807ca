"""Gymnasium conformance, seeded determinism and input validation for every registered id."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lgrasp_env
from policies.oracle_policy import OraclePolicy


@pytest.mark.parametrize("env_id", lgrasp_env.ENV_IDS)
def test_check_env_passes_with_default_kwargs(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_report_timings_adds_wall_clock_timings():
    env = gym.make("LangGrasp-Single-v0", report_timings=True)
    _, info = env.reset(seed=0)
    assert info["timings"]["reset"] > 0 and info["timings"]["render"] > 0
    _, _, _, _, step = env.step(np.array([112, 112, 0.0, 40, 15], dtype=np.float32))
    assert step["timings"]["step"] > 0 and step["timings"]["total"] >= step["timings"]["step"]
    env.close()


def test_report_timings_adds_cpu_of_the_accepted_layout_and_motion(monkeypatch):
    """physics_cpu is the process CPU of the episode's own mj_step calls: at reset the
    settling of the layout that was kept (not of rejected ones), at step the motion."""
    import time

    from lgrasp_env.envs import episode_builder

    reports = []
    settle = episode_builder.settle

    def recording_settle(*args, **kwargs):
        reports.append(settle(*args, **kwargs))
        return reports[-1]

    monkeypatch.setattr(episode_builder, "settle", recording_settle)
    env = gym.make("LangGrasp-Cluttered-v0", report_timings=True)
    for seed in range(3):
        reports.clear()
        cpu = time.process_time()
        obs, info = env.reset(seed=seed)
        reset_cpu = time.process_time() - cpu
        kept = reports[-1]
        assert info["physics_steps"] == kept.steps
        assert info["timings"]["physics_cpu"] == kept.physics_cpu_s > 0
        assert sum(r.physics_cpu_s for r in reports) + info["timings"]["render_cpu"] <= reset_cpu
        policy = OraclePolicy()
        policy.reset(env)
        cpu = time.process_time()
        _, _, _, _, step = env.step(policy.act(obs))
        step_cpu = time.process_time() - cpu
        assert step["physics_steps"] > 0 and 0 < step["timings"]["physics_cpu"] <= step_cpu
    env.close()


def _episode(env, seed):
    obs, info = env.reset(seed=seed)
    policy = OraclePolicy()
    policy.reset(env)
    _, reward, terminated, _, step_info = env.step(policy.act(obs))
    return obs, info, reward, terminated, step_info


@pytest.mark.parametrize("fixture", ["single_env", "cluttered_env"])
def test_same_seed_gives_identical_episode(fixture, request):
    env = request.getfixturevalue(fixture)
    obs_a, info_a, reward_a, _, step_a = _episode(env, 11)
    obs_b, info_b, reward_b, _, step_b = _episode(env, 11)
    assert np.array_equal(obs_a["rgb"], obs_b["rgb"])
    assert np.array_equal(obs_a["depth"], obs_b["depth"])
    assert obs_a["instruction"] == obs_b["instruction"]
    assert info_a["objects"] == info_b["objects"]
    assert reward_a == reward_b
    keys = ("success", "failure_reason", "lifted_object", "aimed_object", "executed_pose")
    for key in (*keys, "target_rise"):
        assert step_a[key] == step_b[key], key


@pytest.mark.parametrize("fixture", ["single_env", "cluttered_env"])
def test_different_seeds_give_different_scenes(fixture, request):
    env = request.getfixturevalue(fixture)
    obs_a, info_a = env.reset(seed=1)
    obs_b, info_b = env.reset(seed=2)
    assert not np.array_equal(obs_a["rgb"], obs_b["rgb"])
    assert info_a["objects"] != info_b["objects"]


def test_observation_contents(cluttered_env):
    obs, info = cluttered_env.reset(seed=3)
    assert obs["rgb"].shape == (224, 224, 3) and obs["rgb"].dtype == np.uint8
    assert obs["depth"].shape == (224, 224) and obs["depth"].dtype == np.float32
    camera_height = obs["extrinsics"][2, 3]
    # Depth is metres along the optical axis: the table lies about camera-height away.
    assert abs(np.median(obs["depth"]) - camera_height) < 0.02
    assert 4 <= len(info["objects"]) <= 8
    assert info["target"] in {o["object_id"] for o in info["objects"]}
    assert obs["instruction"] == info["instruction"]
    assert info["instruction_meta"]["expression_type"] in {
        "name",
        "category",
        "attribute",
        "relation",
    }


BAD_ACTIONS = [
    ([math.nan, 100, 0.0, 30, 10], "'x'"),
    ([100, math.inf, 0.0, 30, 10], "'y'"),
    ([100, 100, math.nan, 30, 10], "'angle'"),
    ([100, 100, 0.0, 0.0, 10], "'width'"),
    ([100, 100, 0.0, -5.0, 10], "'width'"),
    ([100, 100, 0.0, 30, 0.0], "'height'"),
    ([-1.0, 100, 0.0, 30, 10], "'x'"),
    ([100, 224.0, 0.0, 30, 10], "'y'"),
]


@pytest.mark.parametrize(("action", "field"), BAD_ACTIONS)
def test_invalid_action_raises_naming_the_field(single_env, action, field):
    single_env.reset(seed=5)
    data = single_env.unwrapped.data
    before_time, before_qpos = data.time, data.qpos.copy()
    with pytest.raises(ValueError, match=field):
        single_env.step(np.array(action, dtype=np.float32))
    assert data.time == before_time  # nothing was executed
    assert np.array_equal(data.qpos, before_qpos)


def test_wrong_action_shape_raises(single_env):
    single_env.reset(seed=5)
    with pytest.raises(ValueError, match="5 fields"):
        single_env.step(np.zeros(3, dtype=np.float32))


def test_step_after_termination_raises(single_env):
    obs, _ = single_env.reset(seed=6)
    single_env.step(np.array([112, 112, 0.0, 40, 15], dtype=np.float32))
    with pytest.raises(RuntimeError, match="reset"):
        single_env.step(np.array([112, 112, 0.0, 40, 15], dtype=np.float32))


def test_unknown_options_list_valid_choices():
    with pytest.raises(KeyError, match="primitives"):
        gym.make("LangGrasp-Single-v0", object_set="no_such_set")
    with pytest.raises(KeyError, match="seen"):
        gym.make("LangGrasp-Single-v0", object_split="sometimes")
    with pytest.raises(KeyError, match="rectangle"):
        gym.make("LangGrasp-Single-v0", action_mode="joystick")


def test_object_set_without_graspable_objects_is_refused():
    from lgrasp_env.exceptions import SceneError
    from lgrasp_env.objects.object_model import without_grasps_wider_than
    from lgrasp_env.objects.object_set import ObjectSet, load_object_set

    primitives = load_object_set("primitives")
    clutter_only = ObjectSet(
        "clutter", tuple(without_grasps_wider_than(o, 0.0) for o in primitives.objects[:4])
    )
    with pytest.raises(SceneError, match="no graspable object"):
        gym.make("LangGrasp-Single-v0", object_set=clutter_only)
