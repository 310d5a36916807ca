"""Stable resting poses of an object on a table, from its convex hull (trimesh)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from lgrasp_env.objects.object_model import RestingPose

if TYPE_CHECKING:
    import trimesh


@dataclass(frozen=True)
class RestingPoseConfig:
    """Which of trimesh's stable poses to keep."""

    min_probability: float = 0.06
    """Drop poses less likely than this (quasi-static drop probability)."""
    max_poses: int = 4
    """Keep at most this many of the likeliest poses."""
    n_samples: int = 1
    """Perturbed CoM samples per face in trimesh's estimate (1: the CoM itself)."""


def matrix_to_quat(rotation: np.ndarray) -> tuple[float, float, float, float]:
    """3x3 rotation → unit quaternion (w, x, y, z) with w >= 0."""
    import mujoco

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.asarray(rotation, dtype=np.float64).reshape(9))
    quat /= np.linalg.norm(quat)
    if quat[0] < 0:
        quat = -quat
    return tuple(float(q) for q in quat)  # type: ignore[return-value]


def quat_to_matrix(quat: tuple[float, ...] | np.ndarray) -> np.ndarray:
    import mujoco

    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=np.float64))
    return mat.reshape(3, 3)


def resting_height(points: np.ndarray, rotation: np.ndarray) -> float:
    """Height of the object origin above the table when ``points`` rest on it rotated."""
    return float(-np.min(points @ np.asarray(rotation).T, axis=0)[2])


def compute_resting_poses(
    hull: trimesh.Trimesh, center_mass: np.ndarray, config: RestingPoseConfig
) -> list[RestingPose]:
    """Likely stable poses, likeliest first, probabilities renormalised over those kept.

    Stability depends only on the convex hull and the centre of mass, so ``hull`` is the
    hull of the collision geometry and ``center_mass`` the CoM MuJoCo will use.
    """
    import trimesh

    transforms, probs = trimesh.poses.compute_stable_poses(
        hull, center_mass=np.asarray(center_mass), n_samples=config.n_samples
    )
    order = np.argsort(-np.asarray(probs))
    kept = [i for i in order if probs[i] >= config.min_probability][: config.max_poses]
    if not kept:  # a very round object: keep the single likeliest way to lie
        kept = [int(order[0])]
    total = float(sum(probs[i] for i in kept))
    poses = []
    for i in kept:
        rotation = np.asarray(transforms[i])[:3, :3]
        quat = matrix_to_quat(rotation)
        # Recompute from the normalised quaternion so height and quat agree exactly.
        height = resting_height(np.asarray(hull.vertices), quat_to_matrix(quat))
        poses.append(RestingPose(quat=quat, height=height, probability=float(probs[i]) / total))
    return poses
