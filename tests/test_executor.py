"""The mink executor reaches commanded TCP poses on the real (servo-driven) arm."""

from __future__ import annotations

import numpy as np
import pytest

from lgrasp_env.control.executor_config import ExecutorConfig
from lgrasp_env.control.grasp_executor import GraspExecutor
from lgrasp_env.grasp_projection import top_down_pose
from lgrasp_env.robots import kinova_gen3_constants as gen3
from lgrasp_env.scene.arena import TABLE_GEOM
from lgrasp_env.scene.arena_config import ArenaConfig
from lgrasp_env.scene.scene_builder import SceneBuilder


@pytest.fixture(scope="module")
def empty_scene():
    import mujoco

    builder = SceneBuilder(ArenaConfig(), [])
    model = builder.model
    data = mujoco.MjData(model)
    data.qpos[:7] = gen3.OBSERVE_QPOS
    data.ctrl[:7] = gen3.OBSERVE_QPOS
    mujoco.mj_forward(model, data)
    executor = GraspExecutor(model, data, builder.robot_model, TABLE_GEOM, ExecutorConfig())
    return model, data, executor


@pytest.mark.parametrize(
    ("position", "yaw"),
    [((0.5, 0.0, 0.10), 0.0), ((0.38, -0.17, 0.03), 0.7), ((0.62, 0.17, 0.05), -1.2)],
)
def test_reaches_commanded_pose(empty_scene, position, yaw):
    model, data, executor = empty_scene
    seed = np.zeros(executor.ik_nq)
    seed[:7] = data.qpos[:7]
    pose = top_down_pose(np.array(position), np.array([np.cos(yaw), np.sin(yaw), 0.0]))
    q, ik_position_error, ik_angle_error = executor.ik.solve(pose, seed, 300)
    assert ik_position_error < 1e-3 and ik_angle_error < 0.5
    executor.ik.set_q(q)
    assert executor._joint_move(q[:7], 0.0, "test")
    position_error, angle_error = executor._settle(pose, 0.0)
    assert position_error < 0.005, f"{position_error * 1000:.1f} mm"
    assert angle_error < 3.0, f"{angle_error:.2f} deg"


def test_ik_refuses_unreachable_pose(empty_scene):
    model, data, executor = empty_scene
    seed = np.zeros(executor.ik_nq)
    seed[:7] = gen3.HOME_QPOS
    far = top_down_pose(np.array([1.6, 0.0, 0.05]), np.array([0.0, 1.0, 0.0]))
    _, position_error, _ = executor.ik.solve(far, seed, 100)
    assert position_error > 0.1


def test_table_limit_keeps_fingers_out_of_the_table(empty_scene):
    """Commanding the TCP 5 cm into the table: mink's collision limit stops the fingers at
    the surface (within a few millimetres of linearisation error)."""
    import mujoco

    model, data, executor = empty_scene
    seed = np.zeros(executor.ik_nq)
    seed[:7] = gen3.HOME_QPOS
    below = top_down_pose(np.array([0.5, 0.0, -0.05]), np.array([0.0, 1.0, 0.0]))
    _, position_error, _ = executor.ik.solve(below, seed, 300)
    assert position_error > 0.03  # the target itself is not reached
    ik_model, ik_data = executor.ik.model, executor.ik.configuration.data
    fromto = np.zeros(6)
    limit = executor.ik.limits[2]
    distances = [
        mujoco.mj_geomDistance(ik_model, ik_data, a, b, 0.5, fromto) for a, b in limit.geom_id_pairs
    ]
    assert min(distances) > -0.005
