"""The grasp action: its space, parsing into a TCP pose, and the checks made before execution.

A ``rectangle`` action is ``[x, y, angle, width, height]`` in observation pixels, lifted to a
top-down pose with the depth image; a ``pose`` action is a 6-DoF TCP pose plus an opening.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from lgrasp_env.camera_model import CameraModel
from lgrasp_env.exceptions import UnknownNameError
from lgrasp_env.grasp import Grasp, GraspPose
from lgrasp_env.grasp_projection import LiftedGrasp, lift_rectangle
from lgrasp_env.robots import robotiq_2f85_constants as f85
from lgrasp_env.scene.arena_config import ArenaConfig

ACTION_MODES = ("rectangle", "pose")
# Centres this far beyond the workspace are still attempted (objects near its edge).
WORKSPACE_MARGIN = 0.08


def action_space(mode: str, height: int, width: int) -> spaces.Box:
    """``Box(5)`` of rectangles in an ``height`` x ``width`` image, or ``Box(8)`` of poses."""
    if mode not in ACTION_MODES:
        raise UnknownNameError("action_mode", mode, ACTION_MODES)
    if mode == "rectangle":
        high = np.array([width, height, np.pi / 2, width, height], dtype=np.float32)
        low = np.array([0, 0, -np.pi / 2, 0, 0], dtype=np.float32)
        return spaces.Box(low, high, dtype=np.float32)
    return spaces.Box(-np.inf, np.inf, (8,), np.float32)


def parse_action(
    action: object, mode: str, depth: np.ndarray, camera: CameraModel
) -> tuple[LiftedGrasp, Grasp | GraspPose]:
    """Validate ``action`` and lift it to a TCP pose; raises ``InvalidActionError``."""
    if mode == "rectangle":
        grasp = Grasp.from_action(action)
        height, width = depth.shape
        grasp.validate(width, height)
        return lift_rectangle(grasp, depth, camera), grasp
    from lgrasp_env.scene.object_placement import quat_to_matrix

    pose = GraspPose.from_action(action)
    matrix = np.eye(4)
    matrix[:3, :3] = quat_to_matrix(pose.quaternion)
    matrix[:3, 3] = pose.position
    return LiftedGrasp(matrix, min(pose.opening, f85.MAX_OPENING), float("nan")), pose


def scene_top(depth: np.ndarray, camera: CameraModel) -> float:
    """Height of the highest surface the camera sees (m above the table), on a 4-px grid."""
    rows, cols = np.mgrid[0 : depth.shape[0] : 4, 0 : depth.shape[1] : 4]
    pixels = np.stack([cols.ravel(), rows.ravel()], axis=1).astype(np.float64)
    points = camera.deproject(pixels, depth[rows, cols].ravel())
    return float(np.max(points[:, 2]))


def invalid_reason(lifted: LiftedGrasp, arena: ArenaConfig) -> str | None:
    """Why a well-formed grasp cannot be attempted (out of reach, below the table), or None."""
    x, y, z = lifted.pose[:3, 3]
    cx, cy = arena.workspace_center
    hx, hy = arena.workspace_half_size
    if abs(x - cx) > hx + WORKSPACE_MARGIN or abs(y - cy) > hy + WORKSPACE_MARGIN:
        return f"grasp centre ({x:.3f}, {y:.3f}) m is outside the reachable workspace"
    if z < 0.0:
        return f"grasp height {z:.3f} m is below the table"
    return None
