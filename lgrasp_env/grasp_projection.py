"""Between image rectangles and world grasps: lifting a rectangle to a top-down TCP pose with
the depth image (flat table, as in the paper), and projecting ground-truth labels back."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lgrasp_env.camera_model import CameraModel
from lgrasp_env.grasp import Grasp, wrap_angle_half_pi
from lgrasp_env.objects.object_model import GraspLabel
from lgrasp_env.robots import robotiq_2f85_constants as f85

# How far below the top surface under the jaws the TCP goes: half the object's height (the
# equator, where a round object's antipodal contacts are), but at most GRASP_DEPTH so the
# palm (~5 cm above the TCP) stays clear of tall objects (m).
GRASP_DEPTH = 0.035
MIN_TCP_HEIGHT = 0.022  # lowest TCP height above the table: pad bottoms just clear it (m)


@dataclass(frozen=True)
class LiftedGrasp:
    pose: np.ndarray  # 4×4 TCP pose in the world
    opening: float  # m, clamped to the gripper's range
    surface_height: float  # top of whatever lies between the jaws (m above the table)


def top_down_pose(position: np.ndarray, closing_axis: np.ndarray) -> np.ndarray:
    """4×4 TCP pose: approach (z) straight down, closing (y) along a horizontal axis."""
    y_axis = np.array([closing_axis[0], closing_axis[1], 0.0])
    y_axis /= np.linalg.norm(y_axis)
    z_axis = np.array([0.0, 0.0, -1.0])
    pose = np.eye(4)
    pose[:3, :3] = np.stack([np.cross(y_axis, z_axis), y_axis, z_axis], axis=1)
    pose[:3, 3] = position
    return pose


def _pixel_ray_at_height(camera: CameraModel, pixel: np.ndarray, height: float) -> np.ndarray:
    """World point where the ray through ``pixel`` meets the plane z = ``height``."""
    near = camera.deproject(pixel, [1.0])[0]
    origin = camera.camera_to_world[:3, 3]
    t = (height - origin[2]) / (near[2] - origin[2])
    return origin + t * (near - origin)


def _window(centre: float, reach: float, size: int) -> tuple[int, int]:
    """Index range [start, stop) of the pixels within ``reach`` of ``centre``, clipped."""
    if not math.isfinite(centre) or not math.isfinite(reach):
        return 0, size
    return min(max(int(math.floor(centre - reach)), 0), size), min(
        max(int(math.ceil(centre + reach)) + 1, 0), size
    )


def lift_rectangle(
    grasp: Grasp, depth: np.ndarray, camera: CameraModel, table_height: float = 0.0
) -> LiftedGrasp:
    """Top-down TCP pose for an image rectangle.

    The TCP goes half the surface height, at most ``GRASP_DEPTH``, below the highest surface
    inside the central half of the rectangle (the region between the jaws), but never lower
    than ``MIN_TCP_HEIGHT``.
    """
    u = grasp.closing_axis_px
    v = np.array([math.sin(grasp.angle), math.cos(grasp.angle)])
    half_along, half_across = max(grasp.width / 4, 1.0), max(grasp.height / 2, 1.0)
    # Only pixels within the rectangle's bounding circle can be inside it: testing that
    # window instead of the whole image selects the same pixels, ~100x cheaper per candidate.
    reach = math.hypot(half_along, half_across) + 1.0
    r0, r1 = _window(grasp.y, reach, depth.shape[0])
    c0, c1 = _window(grasp.x, reach, depth.shape[1])
    rows, cols = np.mgrid[r0:r1, c0:c1]
    offset = np.stack([cols - grasp.x, rows - grasp.y], axis=-1)
    along, across = offset @ u, offset @ v
    inside = (np.abs(along) <= half_along) & (np.abs(across) <= half_across)
    if inside.any():
        pixels = np.stack([cols[inside], rows[inside]], axis=1).astype(np.float64)
        points = camera.deproject(pixels, depth[r0:r1, c0:c1][inside])
        surface = float(np.percentile(points[:, 2], 95)) - table_height
    else:
        surface = 0.0
    surface = max(surface, 0.0)
    tcp_height = max(surface - min(surface / 2, GRASP_DEPTH), MIN_TCP_HEIGHT)
    centre = _pixel_ray_at_height(camera, np.array([grasp.x, grasp.y]), table_height + tcp_height)
    # Closing axis: the rectangle's axis end points, lifted to the same plane.
    half = u * grasp.width / 2
    end_a = _pixel_ray_at_height(camera, np.array([grasp.x, grasp.y]) - half, centre[2])
    end_b = _pixel_ray_at_height(camera, np.array([grasp.x, grasp.y]) + half, centre[2])
    axis = end_b - end_a
    opening = min(float(np.linalg.norm(axis[:2])), f85.MAX_OPENING)
    return LiftedGrasp(top_down_pose(centre, axis), opening, surface)


def label_to_world(
    label: GraspLabel, body_position: np.ndarray, body_rotation: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A label's centre and closing axis in the world, for a body pose."""
    centre = body_position + body_rotation @ np.asarray(label.center)
    axis = body_rotation @ np.asarray(label.axis)
    return centre, axis / np.linalg.norm(axis)


def project_label(
    label: GraspLabel, body_position: np.ndarray, body_rotation: np.ndarray, camera: CameraModel
) -> Grasp:
    """The image rectangle of a ground-truth label (width = contact distance)."""
    centre, axis = label_to_world(label, body_position, body_rotation)
    ends = np.stack([centre - axis * label.opening / 2, centre + axis * label.opening / 2, centre])
    pixels, depths = camera.project(ends)
    du, dv = pixels[1] - pixels[0]
    angle = wrap_angle_half_pi(math.atan2(-dv, du))
    width = float(np.hypot(du, dv))
    height = label.jaw_height / camera.metres_per_pixel(float(depths[2]))
    return Grasp(float(pixels[2, 0]), float(pixels[2, 1]), angle, width, float(height))
