"""A minimal MuJoCo scene for build-time checks: a table plane, one object, optionally a gripper.

The gripper is the real Menagerie Robotiq 2F-85, welded kinematically under a mocap body
whose frame is the TCP (z = approach, y = closing axis), so a validation drives the TCP
directly without an arm.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from lgrasp_env.objects.object_model import ObjectModel, RestingPose, add_object_to_body

if TYPE_CHECKING:
    import mujoco

OBJECT_PREFIX = "object/"
GRIPPER_PREFIX = "gripper/"
TIMESTEP = 0.002
TCP_TARGET = "tcp_target"
TCP_BODY = "tcp_body"
TCP_JOINT = "tcp_free"


@dataclass(frozen=True)
class SettleResult:
    """Outcome of dropping an object in one resting pose."""

    tilt_deg: float  # change of the object's up direction
    drift: float  # horizontal travel of the origin (m)
    warnings: int  # total MuJoCo warnings raised

    def stable(self, max_tilt_deg: float = 10.0, max_drift: float = 0.02) -> bool:
        return self.warnings == 0 and self.tilt_deg <= max_tilt_deg and self.drift <= max_drift


def build_scene_spec(obj: ObjectModel, with_gripper: bool) -> mujoco.MjSpec:
    """Table plane at z = 0, ``obj`` on a free joint (body ``object``), mocap gripper."""
    import mujoco

    from lgrasp_env.mujoco_warnings import route_mujoco_warnings

    route_mujoco_warnings()  # not into ./MUJOCO_LOG.TXT and stdout

    spec = mujoco.MjSpec()
    spec.option.timestep = TIMESTEP
    # The 2F-85 model is tuned for elliptic cones and a high impratio (as in the env).
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.worldbody.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[1.0, 1.0, 0.05],
        friction=[1, 0.005, 0.0001],
    )
    body = spec.worldbody.add_body(name="object")
    body.add_freejoint(name="object_free")
    add_object_to_body(spec, body, obj, OBJECT_PREFIX)
    if with_gripper:
        _add_mocap_gripper(spec)
    return spec


def _add_mocap_gripper(spec: mujoco.MjSpec) -> None:
    import mujoco

    gripper = load_gripper()
    # Pose of the gripper root in its own TCP frame, so the driven frame becomes the TCP.
    model = load_gripper().compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    tcp = model.site("tcp").id
    rot_tcp = data.site_xmat[tcp].reshape(3, 3)
    mount_pos = -rot_tcp.T @ data.site_xpos[tcp]
    mount_quat = np.zeros(4)
    mujoco.mju_mat2Quat(mount_quat, rot_tcp.T.reshape(9))
    # A mocap body cannot drag what it touches (it teleports with zero velocity, and
    # MuJoCo friction acts on velocities), so a free TCP body follows it through a weld.
    spec.worldbody.add_body(name=TCP_TARGET, mocap=True, pos=[0, 0, 1])
    tcp_body = spec.worldbody.add_body(name=TCP_BODY, pos=[0, 0, 1], gravcomp=1.0)
    tcp_body.add_freejoint(name=TCP_JOINT)
    tcp_body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.005, 0, 0], mass=0.1, contype=0, conaffinity=0
    )
    site = tcp_body.add_site(name="mount", pos=mount_pos.tolist(), quat=mount_quat.tolist())
    spec.attach(gripper, site=site, prefix=GRIPPER_PREFIX)
    for body in spec.bodies:
        if body.name.startswith(GRIPPER_PREFIX):
            body.gravcomp = 1.0  # as the arm's own controller would
    spec.add_equality(
        type=mujoco.mjtEq.mjEQ_WELD,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        name1=TCP_TARGET,
        name2=TCP_BODY,
        solref=[0.005, 1.0],
    )


def set_tcp(model: mujoco.MjModel, data: mujoco.MjData, pos: np.ndarray, quat: np.ndarray) -> None:
    """Teleport both the TCP target and the welded gripper to a pose (at rest)."""
    data.mocap_pos[model.body(TCP_TARGET).mocapid[0]] = pos
    data.mocap_quat[model.body(TCP_TARGET).mocapid[0]] = quat
    joint = model.joint(TCP_JOINT)
    data.qpos[joint.qposadr[0] : joint.qposadr[0] + 7] = [*pos, *quat]
    data.qvel[joint.dofadr[0] : joint.dofadr[0] + 6] = 0.0


def load_gripper() -> mujoco.MjSpec:
    """The suite's 2F-85 (with its ``tcp`` site); built from Menagerie if that is absent."""
    try:
        from lgrasp_env.robots.kinova_gen3 import load_gripper_spec
    except ImportError:  # the robot module is optional for the object pipeline
        import mujoco

        from lgrasp_env.paths import ensure_menagerie_root

        ensure_menagerie_root()
        import mujoco_menagerie

        spec = mujoco_menagerie.get("robotiq_2f85").spec("2f85")
        spec.body("base").add_site(name="tcp", pos=[0, 0, 0.138], type=mujoco.mjtGeom.mjGEOM_SPHERE)
        return spec
    return load_gripper_spec()


def place_object(model: mujoco.MjModel, data: mujoco.MjData, pose: RestingPose) -> None:
    """Put the object in ``pose`` at the origin (yaw 0), at rest, just touching the table."""
    qadr = model.joint("object_free").qposadr[0]
    data.qpos[qadr : qadr + 3] = [0.0, 0.0, pose.height]
    data.qpos[qadr + 3 : qadr + 7] = pose.quat
    dadr = model.joint("object_free").dofadr[0]
    data.qvel[dadr : dadr + 6] = 0.0


def object_pose(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    qadr = model.joint("object_free").qposadr[0]
    return data.qpos[qadr : qadr + 3].copy(), data.qpos[qadr + 3 : qadr + 7].copy()


def warning_count(data: mujoco.MjData) -> int:
    return int(sum(w.number for w in data.warning))


def settle(obj: ObjectModel, pose: RestingPose, seconds: float = 1.0) -> SettleResult:
    """Drop ``obj`` in ``pose`` on the table and measure how much it moves."""
    import mujoco

    model = build_scene_spec(obj, with_gripper=False).compile()
    data = mujoco.MjData(model)
    place_object(model, data, pose)
    mujoco.mj_forward(model, data)
    pos0, quat0 = object_pose(model, data)
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
    pos1, quat1 = object_pose(model, data)
    return SettleResult(
        tilt_deg=_tilt_deg(quat0, quat1),
        drift=float(np.linalg.norm(pos1[:2] - pos0[:2])),
        warnings=warning_count(data),
    )


def _tilt_deg(quat0: np.ndarray, quat1: np.ndarray) -> float:
    """Angle between the world up axis expressed in the object frame before and after."""
    import mujoco

    ups = []
    for q in (quat0, quat1):
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, q)
        ups.append(mat.reshape(3, 3)[2])  # row 2 = world z in object coordinates
    return float(np.degrees(np.arccos(np.clip(ups[0] @ ups[1], -1.0, 1.0))))
