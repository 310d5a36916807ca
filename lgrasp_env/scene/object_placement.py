"""Episode time: sample non-overlapping resting poses for a scene's objects on the table."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lgrasp_env.exceptions import SceneError
from lgrasp_env.objects.object_model import ObjectModel, RestingPose
from lgrasp_env.scene.arena_config import ArenaConfig


@dataclass(frozen=True)
class Placement:
    pose_index: int
    position: tuple[float, float, float]
    quat: tuple[float, float, float, float]  # wxyz, object frame → world
    radius: float  # footprint radius used for spacing (m)


def quat_multiply(a: Sequence[float], b: Sequence[float]) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def quat_to_matrix(q: Sequence[float]) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def footprint_radius(obj: ObjectModel, pose: RestingPose) -> float:
    """Radius about the object origin of its table footprint in a resting pose (m)."""
    half = np.asarray(obj.extent) / 2
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    if obj.collision and obj.collision[0].type != "mesh":
        corners = corners + np.asarray(obj.collision[0].pos)
    rotated = corners @ quat_to_matrix(pose.quat).T
    return float(np.max(np.linalg.norm(rotated[:, :2], axis=1)))


def _sample_pose_index(obj: ObjectModel, rng: np.random.Generator, graspable_only: bool) -> int:
    weights = np.array([p.probability for p in obj.resting_poses], dtype=np.float64)
    if graspable_only and obj.graspable:
        weights *= np.array([bool(p.grasps) for p in obj.resting_poses], dtype=np.float64)
    return int(rng.choice(len(weights), p=weights / weights.sum()))


def sample_placements(
    objects: Sequence[ObjectModel],
    arena: ArenaConfig,
    rng: np.random.Generator,
    touching_probability: float = 0.0,
    max_tries: int = 200,
    graspable_poses_only: bool = False,
) -> list[Placement]:
    """Poses for ``objects`` inside the workspace with disjoint footprints.

    With ``touching_probability`` > 0 an object is, with that probability, placed right
    next to one already placed (footprints just touching), so clutter has contacts. With
    ``graspable_poses_only`` a graspable object only takes resting poses that have grasps.
    """
    cx, cy = arena.workspace_center
    hx, hy = arena.workspace_half_size
    pose_indices = [_sample_pose_index(obj, rng, graspable_poses_only) for obj in objects]
    radii = [
        footprint_radius(o, o.resting_poses[i]) for o, i in zip(objects, pose_indices, strict=True)
    ]
    placed: dict[int, Placement] = {}
    # Largest footprints first: greedy packing fails far less often that way.
    for index in sorted(range(len(objects)), key=lambda i: -radii[i]):
        obj, pose_index, radius = objects[index], pose_indices[index], radii[index]
        pose = obj.resting_poses[pose_index]
        if radius > min(hx, hy):
            raise SceneError(f"object {obj.id!r} (footprint radius {radius:.3f} m) does not fit")
        placements = list(placed.values())
        for _ in range(max_tries):
            yaw = rng.uniform(-math.pi, math.pi)
            if placements and rng.random() < touching_probability:
                anchor = placements[int(rng.integers(len(placements)))]
                direction = rng.uniform(-math.pi, math.pi)
                distance = anchor.radius + radius + rng.uniform(0.0, 0.005)
                x = anchor.position[0] + distance * math.cos(direction)
                y = anchor.position[1] + distance * math.sin(direction)
            else:
                x = rng.uniform(cx - hx + radius, cx + hx - radius)
                y = rng.uniform(cy - hy + radius, cy + hy - radius)
            if abs(x - cx) > hx - radius or abs(y - cy) > hy - radius:
                continue
            if all(
                math.hypot(x - p.position[0], y - p.position[1]) >= p.radius + radius
                for p in placements
            ):
                break
        else:
            raise SceneError(f"could not place object {obj.id!r} without overlap")
        yaw_quat = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        quat = quat_multiply(yaw_quat, pose.quat)
        z = pose.height + 0.002  # a hair above the table; the settle step drops it
        placed[index] = Placement(
            pose_index,
            (x, y, z),
            tuple(quat / np.linalg.norm(quat)),
            radius,  # type: ignore[arg-type]
        )
    placements = [placed[i] for i in range(len(objects))]
    return placements


def matrix_to_quat(rotation: np.ndarray) -> np.ndarray:
    """3×3 rotation → unit quaternion (wxyz, w >= 0)."""
    import mujoco

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=np.float64).ravel())
    return quat if quat[0] >= 0 else -quat
