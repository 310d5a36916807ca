"""Ground-truth grasps of an object in the current scene: in the world, in the image, and
whether the fingers have room to come down around it (privileged; used by the env to pick a
solvable target, by the oracle and by the dataset generator)."""

from __future__ import annotations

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


def _ray_hit_heights(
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
    pose = lifted.pose
    centre, closing, across = pose[:3, 3], pose[:3, 1], pose[:3, 0]
    bottom = centre[2] - f85.FINGERTIP_BELOW_TCP
    half_open = min(lifted.opening + opening_margin, f85.MAX_OPENING) / 2
    if half_open - lifted.opening / 2 < MIN_SIDE_GAP:
        return False  # too wide for the open gripper to come down around it reliably
    top = 1.0
    fingers = [
        (centre + side * along * closing + offset * across)[:2]
        for side in (-1.0, 1.0)
        for along in half_open + np.linspace(FINGER_CLEARANCE / 2, FINGER_THICKNESS, 4)
        for offset in (-0.013, 0.0, 0.013)
    ]
    palm = [
        centre[:2] + PALM_RADIUS * np.array([np.cos(angle), np.sin(angle)])
        for angle in np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ]
    # All 32 rays in one batch (the answer is the same as casting them one by one and
    # stopping at the first blocked one).
    heights, bodies = _ray_hit_heights(model, data, np.array(fingers + palm), top, rays)
    n = len(fingers)
    # The table (world body) is kept clear by the IK limit and MIN_TCP_HEIGHT.
    if np.any((bodies[:n] > 0) & (heights[:n] > bottom + 0.002)):
        return False
    palm_bottom = centre[2] + PALM_ABOVE_TCP
    return not np.any((heights[n:] > palm_bottom) & (bodies[n:] != target_body))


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
    position = data.xpos[instance.body_id].copy()
    rotation = data.xmat[instance.body_id].reshape(3, 3).copy()
    com = data.xipos[instance.body_id]
    candidates = []
    for pose in instance.model.resting_poses:
        for label in pose.grasps:
            centre, axis = label_to_world(label, position, rotation)
            if abs(axis[2]) > MAX_AXIS_TILT:
                continue
            rectangle = project_label(label, position, rotation, camera)
            if not (0 <= rectangle.x < camera.width and 0 <= rectangle.y < camera.height):
                continue
            lifted = lift_rectangle(rectangle, depth, camera)
            clear = fingers_clear(model, data, lifted, opening_margin, instance.body_id, rays)
            score = float(np.linalg.norm((centre - com)[:2])) + abs(float(axis[2]))
            candidates.append(GraspCandidate(label, centre, axis, rectangle, lifted, clear, score))
    # Labels of every resting pose are tried (settling can tip an object into a neighbouring
    # pose); only those whose closing axis is horizontal now survived the filter above.
    candidates.sort(key=lambda c: (not c.clear, c.score))
    return candidates


def scene_candidates(
    model, data, scene: CompiledScene, camera: CameraModel, depth: np.ndarray, margin: float
) -> dict[str, list[GraspCandidate]]:
    return {
        inst.instance: grasp_candidates(model, data, inst, camera, depth, margin, scene.rays)
        for inst in scene.instances
        if inst.model.graspable
    }
