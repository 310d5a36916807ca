"""lift_rectangle looks only at a window around the rectangle: it must select exactly the pixels
the whole-image test selects, so the executed pose is unchanged to the bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lgrasp_env.camera_model import CameraModel
from lgrasp_env.grasp import Grasp
from lgrasp_env.grasp_projection import GRASP_DEPTH, MIN_TCP_HEIGHT, lift_rectangle


def _surface_whole_image(grasp: Grasp, depth: np.ndarray, camera: CameraModel) -> float:
    """The pre-window computation: every pixel of the image tested against the rectangle."""
    u = grasp.closing_axis_px
    v = np.array([math.sin(grasp.angle), math.cos(grasp.angle)])
    rows, cols = np.mgrid[0 : depth.shape[0], 0 : depth.shape[1]]
    offset = np.stack([cols - grasp.x, rows - grasp.y], axis=-1)
    along, across = offset @ u, offset @ v
    inside = (np.abs(along) <= max(grasp.width / 4, 1.0)) & (
        np.abs(across) <= max(grasp.height / 2, 1.0)
    )
    if not inside.any():
        return 0.0
    pixels = np.stack([cols[inside], rows[inside]], axis=1).astype(np.float64)
    points = camera.deproject(pixels, depth[inside])
    return max(float(np.percentile(points[:, 2], 95)), 0.0)


@pytest.fixture(scope="module")
def scene():
    import gymnasium as gym

    import lgrasp_env  # noqa: F401

    env = gym.make("LangGrasp-Cluttered-v0", object_set="primitives")
    env.reset(seed=4)
    yield env.unwrapped.depth.copy(), env.unwrapped.camera
    env.close()


def test_window_selects_the_same_pixels_as_the_whole_image(scene) -> None:
    depth, camera = scene
    rng = np.random.default_rng(0)
    h, w = depth.shape
    for _ in range(300):
        grasp = Grasp(
            float(rng.uniform(-5, w + 5)),
            float(rng.uniform(-5, h + 5)),
            float(rng.uniform(-math.pi / 2, math.pi / 2)),
            float(rng.choice([0.5, 3.0, rng.uniform(1, 120)])),
            float(rng.choice([0.5, 2.0, rng.uniform(1, 60)])),
        )
        surface = _surface_whole_image(grasp, depth, camera)
        lifted = lift_rectangle(grasp, depth, camera)
        assert lifted.surface_height == surface
        expected_tcp = max(surface - min(surface / 2, GRASP_DEPTH), MIN_TCP_HEIGHT)
        assert lifted.pose[2, 3] == pytest.approx(expected_tcp, abs=1e-12)
