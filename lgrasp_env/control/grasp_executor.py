"""GraspExecutor: runs pregrasp → descend → close → lift → hold on the physics model."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from lgrasp_env.control.executor_config import ExecutorConfig
from lgrasp_env.control.ik_solver import IKSolver, pose_error
from lgrasp_env.robots import kinova_gen3_constants as gen3
from lgrasp_env.robots import robotiq_2f85_constants as f85
from lgrasp_env.robots.kinova_gen3 import gripper_name, tcp_site_name

PHASES = ("transit", "descend", "close", "lift", "hold")


@dataclass
class ExecutionResult:
    """What happened during one pick. ``failed_phase`` is None when every phase completed."""

    failed_phase: str | None = None
    failure: str | None = None  # "ik_unreachable" | "collision" | "physics_error"
    detail: str = ""
    reach_error: tuple[float, float] = (float("nan"), float("nan"))  # at the grasp pose (m, deg)
    phase_times: dict[str, float] = field(default_factory=dict)  # simulated seconds per phase
    ik_seconds: float = 0.0
    physics_seconds: float = 0.0
    physics_cpu_seconds: float = 0.0  # process CPU time of the same mj_step calls
    physics_steps: int = 0
    warnings: dict[str, int] = field(default_factory=dict)


def _min_jerk(s: float) -> float:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


class GraspExecutor:
    """Executes a top-down or 6-DoF TCP grasp on ``model``/``data`` with mink IK."""

    def __init__(self, model, data, ik_model, table_geom: str, config: ExecutorConfig):
        import mujoco

        self.model, self.data, self.config = model, data, config
        self.ik = IKSolver(ik_model, table_geom, posture_qpos=np.zeros(ik_model.nq))
        self.ik_nq = ik_model.nq
        arm_joint_ids = [model.joint(name).id for name in gen3.ARM_JOINTS]
        self.arm_qpos = np.array([model.jnt_qposadr[j] for j in arm_joint_ids])
        if not np.array_equal(self.arm_qpos, np.arange(7)):
            raise RuntimeError("the robot's joints must come first in the scene model")
        self.arm_actuators = np.array([model.actuator(name).id for name in gen3.ARM_ACTUATORS])
        self.gripper_actuator = model.actuator(gripper_name(f85.ACTUATOR)).id
        self.site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, tcp_site_name())
        self.substeps = max(1, round(config.control_dt / model.opt.timestep))
        # Velocity feed-forward for the position servos (force = kp (ctrl - q) - kv qdot):
        # commanding q + (kv / kp) qdot removes their steady tracking lag, which otherwise
        # drags the fingers sideways into the object while descending.
        kp = model.actuator_gainprm[self.arm_actuators, 0]
        kv = -model.actuator_biasprm[self.arm_actuators, 2]
        self.servo_lead = kv / kp
        self._result = ExecutionResult()
        self.on_control_step: Callable[[], None] | None = None  # e.g. a video frame grabber

    # -- low level ------------------------------------------------------------------------
    def _advance(
        self,
        arm_command: np.ndarray,
        gripper_ctrl: float,
        steps: int,
        arm_velocity: np.ndarray | None = None,
    ) -> bool:
        """Hold a command for ``steps`` physics steps; False on a physics warning."""
        import mujoco

        lead = 0.0 if arm_velocity is None else self.servo_lead * arm_velocity
        self.data.ctrl[self.arm_actuators] = arm_command + lead
        self.data.ctrl[self.gripper_actuator] = gripper_ctrl
        start, cpu_start = time.perf_counter(), time.process_time()
        for _ in range(steps):
            mujoco.mj_step(self.model, self.data)
        self._result.physics_seconds += time.perf_counter() - start
        self._result.physics_cpu_seconds += time.process_time() - cpu_start
        self._result.physics_steps += steps
        if self.on_control_step is not None:
            self.on_control_step()
        bad = [
            mujoco.mjtWarning(i).name
            for i in range(len(self.data.warning))
            if self.data.warning[i].number > 0
        ]
        if bad or not np.all(np.isfinite(self.data.qpos)):
            self._result.warnings = {
                mujoco.mjtWarning(i).name: int(self.data.warning[i].number)
                for i in range(len(self.data.warning))
                if self.data.warning[i].number > 0
            }
            return False
        return True

    def _fail(self, phase: str, failure: str, detail: str) -> ExecutionResult:
        self._result.failed_phase, self._result.failure, self._result.detail = (
            phase,
            failure,
            detail,
        )
        return self._result

    def physical_error(self, target: np.ndarray) -> tuple[float, float]:
        return pose_error(self.model, self.data, self.site_id, target)

    # -- phases ---------------------------------------------------------------------------
    def _joint_move(self, q_goal: np.ndarray, gripper_ctrl: float, phase: str) -> bool:
        q_start = self.data.ctrl[self.arm_actuators].copy()
        span = float(np.max(np.abs(q_goal - q_start)))
        # Peak speed of a minimum-jerk profile is 1.875 × the mean speed.
        duration = max(0.2, 1.875 * span / self.config.transit_speed)
        steps = max(1, round(duration / self.config.control_dt))
        for k in range(1, steps + 1):
            q = q_start + (q_goal - q_start) * _min_jerk(k / steps)
            s = k / steps
            velocity = (q_goal - q_start) * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
            if not self._advance(q, gripper_ctrl, self.substeps, velocity):
                return False
        self._result.phase_times[phase] = self._result.phase_times.get(phase, 0.0) + (
            steps * self.config.control_dt
        )
        return True

    def _solve_pregrasp(
        self, pregrasp: np.ndarray, via_qpos: np.ndarray
    ) -> tuple[np.ndarray, float, float, bool]:
        """IK for the pregrasp from the via configuration. A parallel gripper is symmetric
        under a half turn about its approach axis: try both and keep the smaller wrist turn."""
        best = None
        for flip in (False, True):
            target = pregrasp.copy()
            if flip:
                target[:3, :2] = -target[:3, :2]
            q, pos_err, ang_err = self.ik.solve(target, via_qpos, self.config.ik_max_iterations)
            cost = float(np.max(np.abs(q[:7] - via_qpos[:7]))) + 10.0 * (pos_err > 1e-3)
            if best is None or cost < best[0]:
                best = (cost, q, pos_err, ang_err, flip)
        _, q, pos_err, ang_err, flip = best
        return q, pos_err, ang_err, flip

    def _cartesian_move(
        self, start: np.ndarray, goal: np.ndarray, gripper_ctrl: float, phase: str
    ) -> bool:
        distance = float(np.linalg.norm(goal[:3, 3] - start[:3, 3]))
        steps = max(1, round(distance / self.config.cartesian_speed / self.config.control_dt))
        target = goal.copy()
        for k in range(1, steps + 1):
            target[:3, 3] = start[:3, 3] + (goal[:3, 3] - start[:3, 3]) * _min_jerk(k / steps)
            t0 = time.perf_counter()
            velocity = self.ik.step(target, self.config.control_dt)
            self._result.ik_seconds += time.perf_counter() - t0
            if not self._advance(self.ik.q[:7], gripper_ctrl, self.substeps, velocity[:7]):
                return False
        self._result.phase_times[phase] = steps * self.config.control_dt
        return True

    def _wait(self, gripper_ctrl: float, seconds: float, phase: str) -> bool:
        steps = max(1, round(seconds / self.config.control_dt))
        for _ in range(steps):
            if not self._advance(self.ik.q[:7], gripper_ctrl, self.substeps):
                return False
        self._result.phase_times[phase] = self._result.phase_times.get(phase, 0.0) + seconds
        return True

    def _settle(self, target: np.ndarray, gripper_ctrl: float) -> tuple[float, float]:
        """Let the servos catch up with the command; returns the final physical error."""
        steps = max(1, round(self.config.settle_time / self.config.control_dt))
        error = self.physical_error(target)
        for _ in range(steps):
            if error[0] < self.config.position_tolerance / 2 and error[1] < 1.0:
                break
            self._advance(self.ik.q[:7], gripper_ctrl, self.substeps)
            error = self.physical_error(target)
        return error

    # -- public ---------------------------------------------------------------------------
    def commanded_tcp_pose(self) -> np.ndarray:
        """The 4×4 world pose of the TCP the IK currently commands (e.g. the hold pose)."""
        transform = self.ik.configuration.get_transform_frame_to_world(self.ik.tcp_site, "site")
        return transform.as_matrix()

    def follow(self, targets: Iterable[np.ndarray], gripper_ctrl: float, phase: str) -> bool:
        """Track TCP targets (4×4 world), one per control step, with differential IK;
        False on a physics warning. Used by scripted motions after the pick (the shake)."""
        steps = 0
        for target in targets:
            t0 = time.perf_counter()
            velocity = self.ik.step(target, self.config.control_dt)
            self._result.ik_seconds += time.perf_counter() - t0
            if not self._advance(self.ik.q[:7], gripper_ctrl, self.substeps, velocity[:7]):
                return False
            steps += 1
        self._result.phase_times[phase] = self._result.phase_times.get(phase, 0.0) + (
            steps * self.config.control_dt
        )
        return True

    def execute(
        self,
        grasp_pose: np.ndarray,
        opening: float,
        pregrasp_height: float,
        via_qpos: np.ndarray,
        on_phase_end: Callable[[str], None] | None = None,
    ) -> ExecutionResult:
        """Pick with the TCP at ``grasp_pose`` (4×4 world), jaws opened to ``opening`` (m).

        ``pregrasp_height`` is the TCP height of the pregrasp pose above the grasp pose.
        """
        cfg = self.config
        self._result = ExecutionResult()
        open_ctrl = f85.ctrl_for_opening(min(opening + cfg.opening_margin, f85.MAX_OPENING))
        pregrasp = grasp_pose.copy()
        pregrasp[:3, 3] -= grasp_pose[:3, 2] * pregrasp_height  # back along the approach axis
        grasp_pose = grasp_pose.copy()
        lift = grasp_pose.copy()
        lift[2, 3] += cfg.lift_height

        t0 = time.perf_counter()
        q_pre, pos_err, ang_err, flipped = self._solve_pregrasp(pregrasp, via_qpos)
        for pose in (pregrasp, grasp_pose, lift) if flipped else ():
            pose[:3, :2] = -pose[:3, :2]
        q_grasp, grasp_pos_err, grasp_ang_err = self.ik.solve(
            grasp_pose, q_pre, cfg.ik_max_iterations
        )
        self.ik.set_q(q_pre)
        self._result.ik_seconds += time.perf_counter() - t0
        tol_pos, tol_ang = cfg.position_tolerance, cfg.orientation_tolerance_deg
        if pos_err > tol_pos or ang_err > tol_ang:
            return self._fail(
                "transit",
                "ik_unreachable",
                f"pregrasp IK error {pos_err * 1000:.1f} mm, {ang_err:.1f}°",
            )
        if grasp_pos_err > tol_pos or grasp_ang_err > tol_ang:
            return self._fail(
                "transit",
                "ik_unreachable",
                f"grasp IK error {grasp_pos_err * 1000:.1f} mm, {grasp_ang_err:.1f}°",
            )

        # Straight to the pregrasp in joint space: both ends hold the gripper high and
        # pointing down (the via configuration only seeds the IK branch).
        if not self._joint_move(q_pre[:7], open_ctrl, "transit"):
            return self._fail("transit", "physics_error", "simulation became unstable")
        # Let the servos catch up before descending: a lagging wrist would sweep the
        # fingers sideways into the object.
        self._settle(pregrasp, open_ctrl)
        if on_phase_end is not None:
            on_phase_end("transit")
        if not self._cartesian_move(pregrasp, grasp_pose, open_ctrl, "descend"):
            return self._fail("descend", "physics_error", "simulation became unstable")
        if on_phase_end is not None:
            on_phase_end("descend")
        self._result.reach_error = self._settle(grasp_pose, open_ctrl)
        if self._result.reach_error[0] > tol_pos or self._result.reach_error[1] > tol_ang:
            # The command got there but the arm did not: something is in the way.
            return self._fail(
                "descend",
                "collision",
                f"TCP stopped {self._result.reach_error[0] * 1000:.1f} mm / "
                f"{self._result.reach_error[1]:.1f}° short of the grasp pose",
            )
        phases = [
            ("close", lambda: self._wait(f85.CTRL_CLOSED, cfg.close_time, "close")),
            ("lift", lambda: self._cartesian_move(grasp_pose, lift, f85.CTRL_CLOSED, "lift")),
            ("hold", lambda: self._wait(f85.CTRL_CLOSED, cfg.hold_time, "hold")),
        ]
        for name, run in phases:
            if not run():
                return self._fail(name, "physics_error", "simulation became unstable")
            if on_phase_end is not None:
                on_phase_end(name)
        return self._result
