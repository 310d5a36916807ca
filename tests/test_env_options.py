"""Env options: 6-DoF pose actions, several attempts, third-person rendering and video."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from lgrasp_env.scene.arena import CAMERA_NAME
from policies.oracle_policy import OraclePolicy


def test_pose_action_mode_executes_the_oracle_pose():
    env = gym.make("LangGrasp-Single-v0", action_mode="pose")
    assert env.action_space.shape == (8,)
    obs, info = env.reset(seed=1)
    policy = OraclePolicy()
    policy.reset(env)
    action = policy.act(obs)
    assert action.shape == (8,)
    _, _, terminated, _, step = env.step(action)
    assert terminated and step["success"], step
    assert np.allclose(step["executed_pose"]["position"], action[:3], atol=1e-6)
    with pytest.raises(ValueError, match="quaternion"):
        env.reset(seed=1)
        env.step(np.array([0.5, 0.0, 0.05, 0.0, 0.0, 0.0, 0.0, 0.04], dtype=np.float32))
    env.close()


def test_second_attempt_after_a_miss():
    env = gym.make("LangGrasp-Single-v0", max_attempts=2)
    obs, info = env.reset(seed=2)
    unwrapped = env.unwrapped
    target = unwrapped.grasp_candidates()[0].rectangle
    x = target.x + 60 if target.x < 112 else target.x - 60
    obs, _, terminated, _, step = env.step([x, target.y, target.angle, target.width, target.height])
    assert not terminated and step["failure_reason"] == "missed" and step["attempt"] == 1
    policy = OraclePolicy()
    policy.reset(env)
    _, reward, terminated, _, step = env.step(policy.act(obs))
    assert terminated and reward == 1.0 and step["attempt"] == 2
    env.close()


def test_render_modes():
    env = gym.make("LangGrasp-Single-v0", render_mode="rgb_array_list")
    obs, _ = env.reset(seed=0)
    frames = env.render()
    assert len(frames) == 1 and frames[0].ndim == 3
    policy = OraclePolicy()
    policy.reset(env)
    env.step(policy.act(obs))
    frames = env.render()
    assert len(frames) > 50  # the executed motion, for RecordVideo
    assert len(env.render()) == len(frames)  # kept until the next step or reset
    assert not np.array_equal(frames[0], frames[-1])
    env.close()


def test_record_video_writes_the_executed_motion(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(
        gym.make("LangGrasp-Single-v0", render_mode="rgb_array_list"),
        video_folder=str(tmp_path),
        episode_trigger=lambda episode: True,
        disable_logger=True,
    )
    obs, _ = env.reset(seed=0)
    policy = OraclePolicy()
    policy.reset(env)
    env.step(policy.act(obs))
    env.render()  # hands RecordVideo the frames of the executed motion
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 10_000


def test_rgb_array_renders_only_when_asked():
    """rgb_array grabs no motion frames in step (Gymnasium: render on render()); the frames
    rgb_array_list does grab are counted in info["timings"]["render"]."""
    # Timings are opt-in (they would make info differ between identical runs).
    env = gym.make("LangGrasp-Single-v0", render_mode="rgb_array", report_timings=True)
    obs, _ = env.reset(seed=0)
    policy = OraclePolicy()
    policy.reset(env)
    _, _, _, _, step = env.step(policy.act(obs))
    assert env.unwrapped._frames == [] and step["timings"]["render"] == 0.0
    renderer = env.unwrapped._renderer()
    observed_before = renderer.rgbd(env.unwrapped.data, CAMERA_NAME)[0]
    frame = env.render()
    # The third-person view (drawn without shadows) leaves the policy's camera as it was.
    assert np.array_equal(renderer.rgbd(env.unwrapped.data, CAMERA_NAME)[0], observed_before)
    assert frame.shape == (*env.unwrapped.render_size, 3) and min(frame.shape[:2]) >= 480
    assert env.unwrapped.last_render_seconds > 0.0
    env.close()

    env = gym.make("LangGrasp-Single-v0", render_mode="rgb_array_list", report_timings=True)
    obs, _ = env.reset(seed=0)
    policy.reset(env)
    _, _, _, _, step = env.step(policy.act(obs))
    frames = env.render()
    assert 0.0 < step["timings"]["render"] <= step["timings"]["step"]
    assert frames[0].shape == (*env.unwrapped.render_size, 3)
    env.close()
