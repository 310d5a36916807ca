"""The built-in primitives: analytic antipodal grasps, a fixed split, valid physics."""

from __future__ import annotations

import mujoco
import numpy as np

from lgrasp_env.objects.object_model import add_object_to_body
from lgrasp_env.objects.object_set import load_object_set


def test_set_and_split():
    objects = load_object_set("primitives")
    assert len(objects.objects) == 48
    seen, unseen = objects.select("seen"), objects.select("unseen")
    assert len(seen) + len(unseen) == 48 and not {o.id for o in seen} & {o.id for o in unseen}
    assert {o.category for o in unseen} == {"block", "cylinder", "ball", "capsule"}


def test_block_grasps_are_antipodal():
    block = load_object_set("primitives").get("large_red_block")
    half = block.collision[0].size[0]
    for grasp in block.resting_poses[0].grasps:
        axis = np.abs(np.asarray(grasp.axis))
        assert np.isclose(axis.max(), 1.0)  # perpendicular to a pair of faces
        assert np.isclose(grasp.opening, 2 * half)
        assert abs(np.asarray(grasp.center)[np.argmax(axis)]) < 1e-12


def test_every_primitive_rests_without_warnings():
    objects = load_object_set("primitives").objects
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.1])
    for index, obj in enumerate(objects):
        pose = obj.resting_poses[0]
        body = spec.worldbody.add_body(
            name=obj.id,
            pos=[0.15 * (index % 8), 0.15 * (index // 8), pose.height + 0.001],
            quat=list(pose.quat),
        )
        body.add_freejoint()
        add_object_to_body(spec, body, obj, prefix=f"{obj.id}/")
    model = spec.compile()
    data = mujoco.MjData(model)
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning)
    for obj in objects:
        body = model.body(obj.id).id
        assert abs(data.xpos[body][2] - obj.resting_poses[0].height) < 0.003, obj.id
        assert np.linalg.norm(data.cvel[body]) < 0.01, obj.id
        assert np.isclose(model.body_mass[body], obj.mass)
