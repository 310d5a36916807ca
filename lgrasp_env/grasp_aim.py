"""Which object a grasp is aimed at: the one whose surface lies between its jaws.

A failed pick is either a grounding error (the policy went for another object) or a grasping
error (it went for the named object and did not lift it). ``wrong_object`` names the first
only when the other object came up; a collision or a miss says nothing about it. The aim is
read from the scene as the action found it, before anything moves: rays cast straight down on
a grid over the central half of the span between the pads (where ``lift_rectangle`` measures
the surface), and the scene object that most of them hit first. A rectangle action and a
pose action are read the same way, from the TCP pose they are executed as.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from lgrasp_env.grasp_candidates import ray_hit_heights
from lgrasp_env.grasp_projection import LiftedGrasp
from lgrasp_env.scene.scene_builder import CompiledScene, ObjectInstance

AIM_ALONG = 5  # rays along the closing axis, over the central half of the opening
AIM_ACROSS = 3  # rays across it, over the width of the pads
PAD_HALF_WIDTH = 0.01  # half the 2F-85 pad's width (m)
RAY_START_HEIGHT = 1.0  # above every object, below nothing (the arm waits beside the table; m)


def aim_points(lifted: LiftedGrasp) -> np.ndarray:
    """(AIM_ALONG * AIM_ACROSS, 2) world (x, y) of the rays: the central half of the span
    between the pads, over the pads' width."""
    pose = lifted.pose
    centre, closing, across = pose[:3, 3], pose[:3, 1], pose[:3, 0]
    along = np.linspace(-lifted.opening / 4, lifted.opening / 4, AIM_ALONG)
    sideways = np.linspace(-PAD_HALF_WIDTH, PAD_HALF_WIDTH, AIM_ACROSS)
    points = (
        centre[None, None, :]
        + along[:, None, None] * closing[None, None, :]
        + sideways[None, :, None] * across[None, None, :]
    )
    return points.reshape(-1, 3)[:, :2]


def aimed_instance(model, data, scene: CompiledScene, lifted: LiftedGrasp) -> ObjectInstance | None:
    """The scene object under most of the jaws' rays (ties: the first instance), or None
    when none of them meets an object (the table, or nothing, between the jaws)."""
    if not np.all(np.isfinite(lifted.pose[:3, :])) or not np.isfinite(lifted.opening):
        return None
    _, bodies = ray_hit_heights(model, data, aim_points(lifted), RAY_START_HEIGHT, scene.rays)
    by_body = {inst.body_id: inst for inst in scene.instances}
    hits = Counter(int(b) for b in bodies if int(b) in by_body)
    if not hits:
        return None
    most = max(hits.values())
    return next(inst for inst in scene.instances if hits.get(inst.body_id, 0) == most)
