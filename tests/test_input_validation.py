"""Degenerate finite actions and bad constructor arguments raise before anything runs, naming
the field and its valid range (no NaN reaches MuJoCo, no raw numpy/ZeroDivision errors)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from lgrasp_env.exceptions import EnvArgumentError, InvalidActionError
from lgrasp_env.grasp import Grasp, GraspPose

GOOD = [100.0, 100.0, 0.3, 30.0, 10.0]


@pytest.mark.parametrize(
    ("action", "message"),
    [
        ([100, 100, 0.0, 1e-14, 10], r"'width' \(opening\) must be >= 0\.01 px, got 1e-14"),
        ([100, 100, 0.0, 1e300, 10], r"'width' = 1e\+300 is beyond float32"),
        ([100, 100, 1e300, 30, 10], r"'angle' = 1e\+300 is beyond float32"),
        ("abc", r"5 numbers \[x, y, angle, width, height\], got a str: 'abc'"),
        ({"x": 1}, r"got a dict"),
        ([1, 2, "three", 4, 5], r"5 numbers .*'three'"),
        ([1, 2, None, 4, 5], r"'angle' is not finite"),
    ],
)
def test_degenerate_rectangles_name_the_field(single_env, action, message):
    single_env.reset(seed=5)
    data = single_env.unwrapped.data
    before = data.time
    with pytest.raises(InvalidActionError, match=message):
        single_env.step(action)
    assert data.time == before  # nothing moved


def test_tiny_but_usable_width_is_still_valid():
    Grasp(*GOOD[:3], 0.5, 10.0).validate(224, 224)


@pytest.mark.parametrize(
    "quaternion", [[3e38, 0, 0, 0], [3e38, 3e38, 3e38, 3e38], [3e-5, 0, 4e-5, 0]]
)
def test_large_or_small_quaternions_normalise_to_finite_unit_quaternions(quaternion):
    pose = GraspPose.from_action([0.5, 0.0, 0.1, *quaternion, 0.05])
    q = np.asarray(pose.quaternion)
    assert np.all(np.isfinite(q)) and np.linalg.norm(q) == pytest.approx(1.0)
    expected = np.asarray(quaternion, dtype=np.float64) / max(abs(v) for v in quaternion)
    assert np.allclose(q, expected / np.linalg.norm(expected))


def test_pose_action_fields_are_named():
    with pytest.raises(InvalidActionError, match=r"'qx' = 1e\+300 is beyond float32"):
        GraspPose.from_action([0.5, 0.0, 0.1, 1.0, 1e300, 0, 0, 0.05])
    with pytest.raises(InvalidActionError, match=r"'quaternion' has \(near\) zero norm"):
        GraspPose.from_action([0.5, 0.0, 0.1, 1e-300, 0, 0, 0, 0.05])
    with pytest.raises(InvalidActionError, match=r"8 numbers \[x, y, z, qw"):
        GraspPose.from_action({"x": 0.5})


def test_huge_quaternions_never_reach_mujoco(capfd):
    env = gym.make("LangGrasp-Single-v0", action_mode="pose")
    env.reset(seed=1)
    data = env.unwrapped.data
    before = data.time
    with pytest.raises(InvalidActionError, match=r"'qx' = 1e\+155 is beyond float32"):
        env.step([0.45, 0.0, 0.1, 0.0, 1e155, 0.0, 0.0, 0.05])
    assert data.time == before
    # The largest quaternion a float32 action can hold executes as its unit direction.
    _, _, _, _, info = env.step(np.array([0.45, 0.0, 0.1, 0.0, 3e38, 0.0, 0.0, 0.05]))
    assert info["failure_reason"] != "physics_error"
    assert np.allclose(np.abs(info["executed_pose"]["quaternion"]), [0, 1, 0, 0], atol=1e-9)
    assert "Nan, Inf or huge value" not in capfd.readouterr().out
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"image_size": 0},
            r"image_size must be an int or \(height, width\) of ints in \[32, 4096\]",
        ),
        ({"image_size": -10}, r"image_size .* got -10"),
        ({"image_size": 20000}, r"image_size .* got 20000"),
        ({"image_size": 1}, r"image_size .* got 1"),
        ({"image_size": (224, "x")}, r"image_size"),
        ({"image_size": 224.0}, r"image_size"),
        (
            {"num_objects": (9, 2)},
            r"num_objects must be \(low, high\) of ints with 1 <= low <= high <= 10, got \(9, 2\)",
        ),
        ({"num_objects": (0, 0)}, r"num_objects .* got \(0, 0\)"),
        ({"num_objects": (4, 12)}, r"num_objects .* got \(4, 12\)"),
        ({"num_objects": 5}, r"num_objects .* got 5"),
        (
            {"randomize": "yes"},
            r"randomize must be True, False or a RandomizationConfig, got 'yes'",
        ),
        ({"executor": "x"}, r"executor must be None or an ExecutorConfig, got 'x'"),
        ({"max_attempts": 0}, r"max_attempts must be an int >= 1, got 0"),
        ({"max_attempts": 1.5}, r"max_attempts must be an int >= 1, got 1\.5"),
        ({"report_timings": "no"}, r"report_timings must be True or False"),
        ({"object_set": 3}, r"object_set must be a set name \(.*primitives.*\) or an ObjectSet"),
        ({"object_root": "/tmp"}, r"object_root does not apply to object_set='primitives'"),
    ],
)
def test_bad_constructor_arguments_name_the_field_and_range(kwargs, message):
    with pytest.raises(EnvArgumentError, match=message):
        gym.make("LangGrasp-Cluttered-v0", **kwargs)


def test_constructor_errors_are_value_errors():
    with pytest.raises(ValueError, match="image_size"):
        gym.make("LangGrasp-Single-v0", image_size=0)


def test_non_square_image_sizes_and_bounds_are_accepted():
    env = gym.make("LangGrasp-Cluttered-v0", image_size=(32, 48), num_objects=(1, 10))
    assert env.observation_space["rgb"].shape == (32, 48, 3)
    env.close()
