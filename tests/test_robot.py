"""The menagerie Gen3 + 2F-85 assembly: compiles, moves, and its gripper calibration holds."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lgrasp_env.robots import kinova_gen3_constants as gen3
from lgrasp_env.robots import robotiq_2f85_constants as f85
from lgrasp_env.robots.kinova_gen3 import build_robot_spec, gripper_name, load_gripper_spec


@pytest.fixture(scope="module")
def robot():
    model = build_robot_spec().compile()
    return model, mujoco.MjData(model)


def test_assembly(robot):
    model, _ = robot
    assert model.nu == 8  # 7 arm servos + the gripper
    assert model.site(gripper_name(f85.TCP_SITE)).id >= 0
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


def test_joint_one_is_free_to_turn(robot):
    """The base/shoulder hulls overlap; without the contact exclusion joint 1 locks."""
    model, data = robot
    mujoco.mj_resetData(model, data)
    data.qpos[:7] = gen3.HOME_QPOS
    data.ctrl[:7] = gen3.HOME_QPOS
    data.ctrl[0] = 1.0
    for _ in range(1500):
        mujoco.mj_step(model, data)
    assert abs(data.qpos[0] - 1.0) < 0.02


def test_gravity_compensation_removes_sag(robot):
    model, data = robot
    mujoco.mj_resetData(model, data)
    data.qpos[:7] = gen3.HOME_QPOS
    data.ctrl[:7] = gen3.HOME_QPOS
    mujoco.mj_forward(model, data)
    site = model.site(gripper_name(f85.TCP_SITE)).id
    start = data.site_xpos[site].copy()
    for _ in range(1000):
        mujoco.mj_step(model, data)
    assert np.linalg.norm(data.site_xpos[site] - start) < 0.001


def test_opening_calibration_matches_the_model():
    model = load_gripper_spec().compile()
    data = mujoco.MjData(model)
    base = model.body(f85.BASE_BODY).id
    for gap, ctrl in f85.OPENING_CALIBRATION[1:-1]:
        mujoco.mj_resetData(model, data)
        data.ctrl[0] = ctrl
        for _ in range(1500):
            mujoco.mj_step(model, data)
        rotation = data.xmat[base].reshape(3, 3)
        left = np.mean(
            [rotation.T @ data.geom_xpos[model.geom(n).id] for n in f85.LEFT_PAD_GEOMS], axis=0
        )
        right = np.mean(
            [rotation.T @ data.geom_xpos[model.geom(n).id] for n in f85.RIGHT_PAD_GEOMS], axis=0
        )
        measured = np.linalg.norm(left - right) - 0.008  # pad surfaces, 4 mm half thickness
        assert abs(measured - gap) < 0.002
        assert abs(f85.ctrl_for_opening(gap) - ctrl) < 1e-6
