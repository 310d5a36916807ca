"""Ground-truth grasps of an object in the current scene: in the world, in the image, and
whether the fingers have room to come down around it (privileged; used by the env to pick a
solvable target, by the oracle and by the dataset generator)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lgrasp_env.camera_model import CameraModel
from lgrasp_env.grasp import Grasp
from lgrasp_env.grasp_projection import LiftedGrasp, label_to_world, lift_rectangle, project_label
from lgrasp_env.objects.object_model import GraspLabel
from lgrasp_env.robots import robotiq_2f85_constants as f85
from lgrasp_env.scene.scene_builder import CompiledScene, ObjectInstance
from lgrasp_env.scene.visual_mesh_rays import VisualMeshRays

MAX_AXIS_TILT = 0.26  # |z| of the closing axis: about 15° from horizontal for a top-down pick
FINGER_THICKNESS = 0.024  # finger (pad + follower link) footprint along the closing axis (m)
FINGER_CLEARANCE = 0.008  # free space wanted beyond the opening margin (m)
MIN_SIDE_GAP = 0.006  # open fingers must clear each side of the object by this much (m)
PALM_RADIUS = 0.045  # the 2F-85 body seen from above (m)
PALM_ABOVE_TCP = 0.11  # height of the palm's lower face above the TCP (m)


@dataclass(frozen=True)
class GraspCandidate:
    label: GraspLabel
    center: np.ndarray  # world
    axis: np.ndarray  # world, unit
    rectangle: Grasp  # image pixels
    lifted: LiftedGrasp  # what the env would execute for ``rectangle``
    clear: bool
    score: float  # lower is better


def ray_hit_heights(
    model, data, xy: np.ndarray, top: float, rays: VisualMeshRays | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Height of the first visible surface below each (x, y) row and the body hit (-inf, -1:
    nothing); ``rays``: the scene's caster when the model's visual meshes are placeholders."""
    import mujoco

    starts = np.column_stack([xy, np.full(len(xy), top)])
    down = np.array([0.0, 0.0, -1.0])
    if rays is not None:
        distances, hits = rays.cast_many(model, data, starts, down)
    else:
        distances, hits = np.empty(len(starts)), np.empty(len(starts), dtype=np.int64)
        geom = np.array([-1], dtype=np.int32)
        for k, start in enumerate(starts):
            distances[k] = mujoco.mj_ray(model, data, start, down, None, 1, -1, geom)
            hits[k] = geom[0]
    missed = (distances < 0) | (hits < 0)
    heights = np.where(missed, -np.inf, top - distances)
    bodies = np.where(missed, -1, model.geom_bodyid[np.maximum(hits, 0)])
    return heights, bodies


# The palm's 8 ray directions, each from a scalar cos/sin as the per-candidate loop had them
# (a vectorised np.cos may differ from the scalar one in the last bit).
_PALM_DIRECTIONS = np.array(
    [[np.cos(angle), np.sin(angle)] for angle in np.linspace(0, 2 * np.pi, 8, endpoint=False)]
)
_FINGER_SIDES = np.repeat([-1.0, 1.0], 12)  # (side, along, offset) of the 24 finger rays
_FINGER_ALONG = np.tile(np.repeat(np.linspace(FINGER_CLEARANCE / 2, FINGER_THICKNESS, 4), 3), 2)
_FINGER_OFFSETS = np.tile([-0.013, 0.0, 0.013], 8)
_FINGER_RAYS = len(_FINGER_SIDES)


def _ray_points(lifted: LiftedGrasp, opening_margin: float) -> np.ndarray | None:
    """(x, y) of the 24 finger and 8 palm rays of a grasp, or None when the open gripper is
    too narrow to come down around it."""
    pose = lifted.pose
    centre, closing, across = pose[:3, 3], pose[:3, 1], pose[:3, 0]
    half_open = min(lifted.opening + opening_margin, f85.MAX_OPENING) / 2
    if half_open - lifted.opening / 2 < MIN_SIDE_GAP:
        return None
    along = half_open + _FINGER_ALONG
    fingers = (
        centre + (_FINGER_SIDES * along)[:, None] * closing + _FINGER_OFFSETS[:, None] * across
    )[:, :2]
    palm = centre[:2] + PALM_RADIUS * _PALM_DIRECTIONS
    return np.concatenate([fingers, palm])


def fingers_clear_many(
    model,
    data,
    lifted: Sequence[LiftedGrasp],
    opening_margin: float,
    target_bodies: Sequence[int],
    rays: VisualMeshRays | None = None,
) -> np.ndarray:
    """``fingers_clear`` of each grasp (bool array), every grasp's rays cast in one batch
    (rays do not interact, so each answer is the one-by-one answer)."""
    points = [_ray_points(grasp, opening_margin) for grasp in lifted]
    cast = [k for k, p in enumerate(points) if p is not None]
    clear = np.zeros(len(lifted), dtype=bool)
    if not cast:
        return clear
    top = 1.0
    heights, bodies = ray_hit_heights(
        model, data, np.concatenate([points[k] for k in cast]), top, rays
    )
    per_grasp = len(points[cast[0]])
    heights, bodies = heights.reshape(-1, per_grasp), bodies.reshape(-1, per_grasp)
    n = _FINGER_RAYS
    for row, k in enumerate(cast):
        centre = lifted[k].pose[:3, 3]
        bottom = centre[2] - f85.FINGERTIP_BELOW_TCP
        # The table (world body) is kept clear by the IK limit and MIN_TCP_HEIGHT.
        if np.any((bodies[row, :n] > 0) & (heights[row, :n] > bottom + 0.002)):
            continue
        palm_bottom = centre[2] + PALM_ABOVE_TCP
        palm_blocked = (heights[row, n:] > palm_bottom) & (bodies[row, n:] != target_bodies[k])
        clear[k] = not np.any(palm_blocked)
    return clear


def fingers_clear(
    model,
    data,
    lifted: LiftedGrasp,
    opening_margin: float,
    target_body: int,
    rays: VisualMeshRays | None = None,
) -> bool:
    """True if both fingers and the palm can descend to ``lifted.pose`` without landing on
    anything (the target included, which would mean the opening is too small)."""
    return bool(fingers_clear_many(model, data, [lifted], opening_margin, [target_body], rays)[0])


def _unchecked_candidates(instance: ObjectInstance, data, camera: CameraModel, depth):
    """(label, centre, axis, rectangle, lifted, score) of each label a top-down pick can
    reach now; clearance not yet known."""
    position = data.xpos[instance.body_id].copy()
    rotation = data.xmat[instance.body_id].reshape(3, 3).copy()
    com = data.xipos[instance.body_id]
    found = []
    for pose in instance.model.resting_poses:
        for label in pose.grasps:
            centre, axis = label_to_world(label, position, rotation)
            if abs(axis[2]) > MAX_AXIS_TILT:
                continue
            rectangle = project_label(label, position, rotation, camera)
            if not (0 <= rectangle.x < camera.width and 0 <= rectangle.y < camera.height):
                continue
            lifted = lift_rectangle(rectangle, depth, camera)
            score = float(np.linalg.norm((centre - com)[:2])) + abs(float(axis[2]))
            found.append((label, centre, axis, rectangle, lifted, score))
    # Labels of every resting pose are tried (settling can tip an object into a neighbouring
    # pose); only those whose closing axis is horizontal now survived the filter above.
    return found


def _checked_candidates(
    model, data, instances: Sequence[ObjectInstance], camera, depth, margin, rays
) -> list[list[GraspCandidate]]:
    """Each instance's candidates, best first, with the clearance of all cast in one batch."""
    found = [_unchecked_candidates(inst, data, camera, depth) for inst in instances]
    flat = [(inst.body_id, c) for inst, cands in zip(instances, found, strict=True) for c in cands]
    clear = fingers_clear_many(
        model, data, [c[4] for _, c in flat], margin, [body for body, _ in flat], rays
    )
    out, k = [], 0
    for cands in found:
        candidates = []
        for label, centre, axis, rectangle, lifted, score in cands:
            candidates.append(
                GraspCandidate(label, centre, axis, rectangle, lifted, bool(clear[k]), score)
            )
            k += 1
        candidates.sort(key=lambda c: (not c.clear, c.score))
        out.append(candidates)
    return out


def grasp_candidates(
    model,
    data,
    instance: ObjectInstance,
    camera: CameraModel,
    depth: np.ndarray,
    opening_margin: float,
    rays: VisualMeshRays | None = None,
) -> list[GraspCandidate]:
    """The object's labels that a top-down pick can execute now, best first."""
    return _checked_candidates(model, data, [instance], camera, depth, opening_margin, rays)[0]


def scene_candidates(
    model, data, scene: CompiledScene, camera: CameraModel, depth: np.ndarray, margin: float
) -> dict[str, list[GraspCandidate]]:
    graspable = [inst for inst in scene.instances if inst.model.graspable]
    checked = _checked_candidates(model, data, graspable, camera, depth, margin, scene.rays)
    return {inst.instance: c for inst, c in zip(graspable, checked, strict=True)}
