"""Differential IK for the Gen3 TCP with mink, on a robot-only copy of the scene model.

The solver integrates its own *commanded* configuration; it never re-reads the lagging
physical joint state (doing so makes the arm stall under load).
"""

from __future__ import annotations

import numpy as np

from lgrasp_env.robots import kinova_gen3_constants as gen3
from lgrasp_env.robots.kinova_gen3 import tcp_site_name


def pose_error(model, data, site_id: int, target: np.ndarray) -> tuple[float, float]:
    """Position (m) and orientation (deg) error of a site against a 4×4 world pose."""
    position_error = float(np.linalg.norm(data.site_xpos[site_id] - target[:3, 3]))
    rotation = data.site_xmat[site_id].reshape(3, 3).T @ target[:3, :3]
    cos_angle = np.clip((np.trace(rotation) - 1.0) / 2.0, -1.0, 1.0)
    return position_error, float(np.degrees(np.arccos(cos_angle)))


class IKSolver:
    """mink frame task on the TCP + posture task, with joint, velocity and table limits."""

    def __init__(self, model, table_geom: str, posture_qpos: np.ndarray):
        import mink
        import mujoco

        self.model = model
        self.configuration = mink.Configuration(model)
        self.tcp_site = tcp_site_name()
        self.site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, self.tcp_site)
        self.frame_task = mink.FrameTask(
            self.tcp_site, "site", position_cost=1.0, orientation_cost=1.0, lm_damping=1e-3
        )
        self.posture_task = mink.PostureTask(model, cost=1e-3)
        self.posture_task.set_target(posture_qpos)
        self.tasks = [self.frame_task, self.posture_task]
        gripper_geoms = [
            g
            for g in range(model.ngeom)
            if model.body(model.geom_bodyid[g]).name.startswith(gen3.GRIPPER_PREFIX)
            and model.geom_contype[g] | model.geom_conaffinity[g]
        ]
        self.limits = [
            mink.ConfigurationLimit(model),
            mink.VelocityLimit(
                model, {name: gen3.JOINT_VELOCITY_LIMIT for name in gen3.ARM_JOINTS}
            ),
            mink.CollisionAvoidanceLimit(
                model,
                geom_pairs=[(gripper_geoms, [table_geom])],
                minimum_distance_from_collisions=0.001,
                collision_detection_distance=0.02,
            ),
        ]

    @property
    def q(self) -> np.ndarray:
        return self.configuration.q

    def set_q(self, q: np.ndarray) -> None:
        self.configuration.update(np.asarray(q, dtype=np.float64))

    def step(self, target: np.ndarray, dt: float) -> np.ndarray:
        """One differential-IK step of length ``dt`` towards a 4×4 world pose of the TCP;
        returns the joint velocity it integrated."""
        import mink

        self.frame_task.set_target(
            mink.SE3.from_rotation_and_translation(
                mink.SO3.from_matrix(target[:3, :3]), target[:3, 3]
            )
        )
        velocity = mink.solve_ik(
            self.configuration, self.tasks, dt, solver="daqp", damping=1e-3, limits=self.limits
        )
        self.configuration.integrate_inplace(velocity, dt)
        return velocity

    def error(self, target: np.ndarray) -> tuple[float, float]:
        return pose_error(self.model, self.configuration.data, self.site_id, target)

    def solve(
        self, target: np.ndarray, seed: np.ndarray, max_iterations: int, dt: float = 0.05
    ) -> tuple[np.ndarray, float, float]:
        """Converge from ``seed`` to ``target``; returns (q, position error, angle error)."""
        self.set_q(seed)
        self.posture_task.set_target(np.asarray(seed, dtype=np.float64))  # least joint travel
        position_error, angle_error = self.error(target)
        for _ in range(max_iterations):
            if position_error < 5e-4 and angle_error < 0.3:
                break
            self.step(target, dt)
            position_error, angle_error = self.error(target)
        return self.q.copy(), position_error, angle_error
