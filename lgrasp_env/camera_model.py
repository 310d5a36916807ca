"""Pinhole camera model in OpenCV convention, derived from a MuJoCo camera.

OpenCV camera axes: x right, y down, z forward (along the optical axis). Pixel (u, v) has
u = column (right), v = row (down), integer values at pixel centres, row 0 at the top.
MuJoCo cameras look along their -z with y up, so ``R_cv = R_mujoco @ diag(1, -1, -1)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

_MUJOCO_TO_OPENCV = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics (3×3), camera-to-world extrinsics (4×4) and image size."""

    intrinsics: np.ndarray
    camera_to_world: np.ndarray
    width: int
    height: int

    @classmethod
    def from_mujoco(cls, model, data, camera: str | int, width: int, height: int) -> CameraModel:
        """Read a camera's pose and field of view from a forwarded ``MjData``."""
        import mujoco

        cam_id = (
            camera
            if isinstance(camera, int)
            else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        )
        fovy = math.radians(float(model.cam_fovy[cam_id]))
        focal = (height / 2.0) / math.tan(fovy / 2.0)
        # MuJoCo renders a symmetric frustum: the principal point is the image centre.
        intrinsics = np.array(
            [[focal, 0.0, (width - 1) / 2.0], [0.0, focal, (height - 1) / 2.0], [0.0, 0.0, 1.0]]
        )
        rotation = data.cam_xmat[cam_id].reshape(3, 3) @ _MUJOCO_TO_OPENCV
        camera_to_world = np.eye(4)
        camera_to_world[:3, :3] = rotation
        camera_to_world[:3, 3] = data.cam_xpos[cam_id]
        return cls(intrinsics, camera_to_world, width, height)

    @property
    def world_to_camera(self) -> np.ndarray:
        inverse = np.eye(4)
        rotation = self.camera_to_world[:3, :3]
        inverse[:3, :3] = rotation.T
        inverse[:3, 3] = -rotation.T @ self.camera_to_world[:3, 3]
        return inverse

    def project(self, points_world: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """World points (N, 3) → pixels (N, 2) as (u, v) and their depths (N,) in metres."""
        points = np.atleast_2d(np.asarray(points_world, dtype=np.float64))
        in_camera = points @ self.world_to_camera[:3, :3].T + self.world_to_camera[:3, 3]
        depth = in_camera[:, 2]
        uv = in_camera[:, :2] / depth[:, None]
        pixels = uv @ self.intrinsics[:2, :2].T + self.intrinsics[:2, 2]
        return pixels, depth

    def deproject(self, pixels: npt.ArrayLike, depth: npt.ArrayLike) -> np.ndarray:
        """Pixels (N, 2) as (u, v) with depths (N,) → world points (N, 3)."""
        pixels = np.atleast_2d(np.asarray(pixels, dtype=np.float64))
        depth = np.asarray(depth, dtype=np.float64).reshape(-1)
        fx, fy = self.intrinsics[0, 0], self.intrinsics[1, 1]
        cx, cy = self.intrinsics[0, 2], self.intrinsics[1, 2]
        in_camera = np.stack(
            [(pixels[:, 0] - cx) / fx * depth, (pixels[:, 1] - cy) / fy * depth, depth], axis=1
        )
        return in_camera @ self.camera_to_world[:3, :3].T + self.camera_to_world[:3, 3]

    def metres_per_pixel(self, depth: float) -> float:
        """Size of one pixel on a fronto-parallel plane at ``depth`` metres."""
        return depth / float(self.intrinsics[0, 0])
