"""Camera model conventions: OpenCV intrinsics/extrinsics, row 0 at the top, not mirrored."""

from __future__ import annotations

import math

import numpy as np

from lgrasp_env.grasp import Grasp
from lgrasp_env.grasp_projection import lift_rectangle


def test_project_deproject_round_trip(single_env):
    single_env.reset(seed=0)
    camera = single_env.unwrapped.camera
    points = np.array([[0.45, 0.1, 0.0], [0.6, -0.15, 0.05], [0.5, 0.0, 0.2]])
    pixels, depths = camera.project(points)
    assert np.allclose(camera.deproject(pixels, depths), points, atol=1e-9)


def test_object_appears_where_it_is_projected(cluttered_env):
    """Segmentation at each object's projected centre shows that object (no flip/mirror)."""
    obs, info = cluttered_env.reset(seed=2)
    env = cluttered_env.unwrapped
    segmentation = env.segmentation()
    hits = 0
    for record in info["objects"]:
        top = np.array(record["position"])
        pixel, _ = env.camera.project(top)
        u, v = np.round(pixel[0]).astype(int)
        hits += segmentation[v, u] == record["segmentation_id"]
    assert hits >= len(info["objects"]) - 1  # a neighbour may hide one centre


def test_image_orientation_robot_at_bottom(single_env):
    """World +x (away from the robot) is image up; world +y is image left."""
    single_env.reset(seed=0)
    camera = single_env.unwrapped.camera
    (centre, far, left), _ = camera.project(
        np.array([[0.5, 0.0, 0.0], [0.6, 0.0, 0.0], [0.5, 0.1, 0.0]])
    )
    assert far[1] < centre[1]  # smaller row = higher in the image
    assert left[0] < centre[0]


def test_depth_matches_table_height(single_env):
    obs, _ = single_env.reset(seed=0)
    camera = single_env.unwrapped.camera
    pixels = np.array([[5.0, 5.0], [218.0, 5.0], [5.0, 218.0]])
    points = camera.deproject(
        pixels, obs["depth"][pixels[:, 1].astype(int), pixels[:, 0].astype(int)]
    )
    assert np.allclose(points[:, 2], 0.0, atol=2e-3)  # the table top is z = 0


def test_oracle_rectangle_lifts_onto_the_label(single_env):
    single_env.reset(seed=3)
    env = single_env.unwrapped
    candidate = env.grasp_candidates()[0]
    lifted = lift_rectangle(candidate.rectangle, env.depth, env.camera)
    assert np.linalg.norm(lifted.pose[:2, 3] - candidate.center[:2]) < 0.004
    closing = lifted.pose[:3, 1]
    assert abs(abs(closing @ candidate.axis) - 1.0) < 1e-3
    assert abs(lifted.opening - candidate.label.opening) < 0.004


def test_rectangle_corners_and_grasp_anything_row():
    grasp = Grasp(100.0, 50.0, math.pi / 2, 40.0, 10.0)
    corners = grasp.corners()
    # Closing axis straight up the image: the 40 px sides run along y.
    assert np.allclose(np.ptp(corners[:, 1]), 40.0) and np.allclose(np.ptp(corners[:, 0]), 10.0)
    row = grasp.to_grasp_anything_row(quality=1.0)
    assert row[-1] == -90.0  # Grasp-Anything stores -degrees(angle)
    back = Grasp.from_grasp_anything_row(row)
    assert np.allclose(back.to_action(), grasp.to_action())
