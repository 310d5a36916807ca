"""A policy in its own file, for ``python -m benchmarks.run --policies examples/my_policy.py:MyPolicy``.

It ignores the instruction and grasps the largest thing standing on the table: pixels more
than 1 cm above the table plane (estimated as the depth image's far mode) form a mask, the
rectangle is centred on the mask's centroid and closes along its minor principal axis.
Any class with ``name``, ``reset(env)`` and ``act(obs) -> np.ndarray`` works the same way.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class MyPolicy:
    """Largest-blob heuristic: deterministic, observation-only (no privileged state)."""

    name = "my-policy"

    def __init__(self, min_height_m: float = 0.01, jaw_px: float = 12.0):
        self.min_height_m = min_height_m
        self.jaw_px = jaw_px

    def reset(self, env: Any) -> None:
        del env  # a learned-style policy reads only the observation

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        depth = np.asarray(obs["depth"], dtype=np.float64)
        h, w = depth.shape
        table = np.percentile(depth, 90)  # most of the view is table, the far surface
        ys, xs = np.nonzero(depth < table - self.min_height_m)
        if xs.size < 5:  # nothing on the table: grasp the image centre
            return np.array([w / 2, h / 2, 0.0, 30.0, self.jaw_px], dtype=np.float32)
        points = np.stack([xs, ys], axis=1).astype(np.float64)
        centre = points.mean(axis=0)
        cov = np.cov((points - centre).T)
        eigvals, eigvecs = np.linalg.eigh(cov)
        minor = eigvecs[:, 0]  # close across the object's narrow side
        # Image angle convention of lgrasp_env.Grasp: axis = (cos a, -sin a) in (x, y).
        angle = float(np.arctan2(-minor[1], minor[0]))
        extent = 4.0 * np.sqrt(max(eigvals[0], 1e-6))  # ~ full width of the blob across minor
        width = float(np.clip(extent * 1.4 + 6.0, 8.0, 0.9 * w))
        return np.array([centre[0], centre[1], angle, width, self.jaw_px], dtype=np.float32)
