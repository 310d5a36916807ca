"""Validating grasp candidates in MuJoCo with the real Robotiq 2F-85 on a mocap TCP.

The motion is the env executor's: TCP above the label centre pointing down, closing axis
along the label axis projected onto the table, descend, close, lift, hold. A label is kept
only if the object comes up with the gripper and is still held at the end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lgrasp_env.objects.object_model import GraspLabel, ObjectModel, RestingPose
from lgrasp_env.objects.scanned.resting_poses import quat_to_matrix
from lgrasp_env.objects.scanned.validation_scene import (
    GRIPPER_PREFIX,
    build_scene_spec,
    object_pose,
    place_object,
    set_tcp,
    warning_count,
)
from lgrasp_env.robots.robotiq_2f85_constants import ctrl_for_opening


@dataclass(frozen=True)
class ValidationConfig:
    """Timing and success thresholds of the simulated grasp."""

    approach_height: float = 0.10
    """Start this far above the grasp centre (more if the object is taller)."""
    descend_time: float = 0.5
    """Seconds to descend to the grasp pose."""
    close_time: float = 0.6
    """Seconds to close the fingers (ctrl 255)."""
    lift_height: float = 0.15
    """Lift distance (m), as the env executor."""
    lift_time: float = 0.75
    """Seconds to lift."""
    hold_time: float = 1.0
    """Seconds to hold at the top."""
    min_rise: float = 0.10
    """The object must rise at least this much (m) to count as held (the env's criterion)."""
    opening_margin: float = 0.02
    """Pre-grasp opening = label opening + this margin (m), as the env executor."""


@dataclass(frozen=True)
class GraspOutcome:
    success: bool
    reason: str  # "held", "dropped", "not_lifted", "warning"
    rise: float  # object rise at the end (m)


def tcp_frame_for_label(label: GraspLabel, pose: RestingPose) -> tuple[np.ndarray, np.ndarray]:
    """World TCP position and rotation (columns x, y, z) for ``label`` in ``pose`` at yaw 0."""
    rotation = quat_to_matrix(pose.quat)
    center = rotation @ np.asarray(label.center) + np.array([0.0, 0.0, pose.height])
    axis = rotation @ np.asarray(label.axis)
    y = np.array([axis[0], axis[1], 0.0])
    y /= np.linalg.norm(y)
    z = np.array([0.0, 0.0, -1.0])
    x = np.cross(y, z)
    return center, np.column_stack([x, y, z])


class GraspValidator:
    """One compiled scene per object; ``validate`` resets it for each candidate."""

    def __init__(self, obj: ObjectModel, config: ValidationConfig | None = None):
        import mujoco

        self.obj = obj
        self.config = config or ValidationConfig()
        self.model = build_scene_spec(obj, with_gripper=True).compile()
        self.data = mujoco.MjData(self.model)
        self._mocap = self.model.body("tcp_target").mocapid[0]
        self._actuator = self.model.actuator(GRIPPER_PREFIX + "fingers_actuator").id

    def validate(self, pose: RestingPose, label: GraspLabel) -> GraspOutcome:
        import mujoco

        m, d, cfg = self.model, self.data, self.config
        mujoco.mj_resetData(m, d)
        place_object(m, d, pose)
        center, rotation = tcp_frame_for_label(label, pose)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rotation.reshape(9))
        top = self._object_top(pose)
        start = center + [0.0, 0.0, max(cfg.approach_height, top - center[2] + 0.05)]
        set_tcp(m, d, start, quat)
        d.ctrl[self._actuator] = ctrl_for_opening(min(label.opening + cfg.opening_margin, 0.085))
        mujoco.mj_forward(m, d)
        z0 = object_pose(m, d)[0][2]
        end = center + [0.0, 0.0, cfg.lift_height]
        self._move(start, center, cfg.descend_time)
        d.ctrl[self._actuator] = 255.0
        self._move(center, center, cfg.close_time)
        self._move(center, end, cfg.lift_time)
        lifted = object_pose(m, d)[0][2] - z0
        self._move(end, end, cfg.hold_time)
        rise = float(object_pose(m, d)[0][2] - z0)
        need = cfg.min_rise
        if warning_count(d):
            return GraspOutcome(False, "warning", rise)
        if lifted < need:
            return GraspOutcome(False, "not_lifted", rise)
        if rise < need:
            return GraspOutcome(False, "dropped", rise)
        return GraspOutcome(True, "held", rise)

    def _object_top(self, pose: RestingPose) -> float:
        """Height of the object's top in ``pose`` (from its collision extent)."""
        rotation = quat_to_matrix(pose.quat)
        half = np.asarray(self.obj.extent) / 2
        return pose.height + float(np.abs(rotation[2]) @ half)  # bounding-box bound

    def _move(self, start: np.ndarray, end: np.ndarray, seconds: float) -> None:
        import mujoco

        m, d = self.model, self.data
        steps = max(1, int(round(seconds / m.opt.timestep)))
        for i in range(1, steps + 1):
            d.mocap_pos[self._mocap] = start + (end - start) * (i / steps)
            mujoco.mj_step(m, d)


def validate_grasps(
    obj: ObjectModel, pose: RestingPose, labels: list[GraspLabel], validator: GraspValidator
) -> tuple[list[GraspLabel], dict[str, int]]:
    """The labels that hold, and a count of outcomes by reason."""
    kept, reasons = [], {}
    for label in labels:
        outcome = validator.validate(pose, label)
        reasons[outcome.reason] = reasons.get(outcome.reason, 0) + 1
        if outcome.success:
            kept.append(label)
    return kept, reasons
