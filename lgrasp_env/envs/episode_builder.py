"""Episode time: choose objects, place and settle them, pick the target and its instruction."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lgrasp_env.envs.object_pool_index import ObjectPoolIndex
from lgrasp_env.exceptions import SceneError
from lgrasp_env.language.instruction_templates import Instruction, make_instruction
from lgrasp_env.language.referring_expression import SceneObjectInfo, choose_expression
from lgrasp_env.objects.object_model import ObjectModel
from lgrasp_env.robots import kinova_gen3_constants as gen3
from lgrasp_env.scene.arena_config import ArenaConfig
from lgrasp_env.scene.object_placement import Placement, sample_placements
from lgrasp_env.scene.scene_builder import CompiledScene

SETTLE_MAX_TIME = 2.0  # s of simulated time
SETTLE_SPEED = 2e-3  # m/s and rad/s: below this every object counts as at rest
MAX_PENETRATION = 0.003  # m between objects after placement, before settling
WORKSPACE_MARGIN = 0.03  # objects may drift this far outside the workspace while settling


def choose_objects(
    pool: Sequence[ObjectModel],
    count: int,
    rng: np.random.Generator,
    index: ObjectPoolIndex | None = None,
) -> tuple[ObjectModel, ...]:
    """``count`` distinct objects, at least one graspable; when the pool allows, two of them
    share a category or a colour (so instructions must disambiguate). ``index``: the pool's
    ``ObjectPoolIndex``, kept by the caller across draws (built here when None)."""
    if index is None or index.pool is not pool:
        index = ObjectPoolIndex(pool)
    graspable = index.graspable
    if not graspable:
        raise SceneError("the object pool has no graspable object")
    count = min(count, len(pool))
    first = graspable[int(rng.integers(len(graspable)))]
    rest = index.without(first)
    order = rng.permutation(len(rest))
    chosen = [first] + [rest[i] for i in order[: count - 1]]
    if count >= 2 and not _has_shared_attribute(chosen):
        partners = index.partners(first)
        if partners:
            chosen[-1] = partners[int(rng.integers(len(partners)))]
    return tuple(chosen)


def _has_shared_attribute(objects: Sequence[ObjectModel]) -> bool:
    for i, a in enumerate(objects):
        for b in objects[i + 1 :]:
            if a.category == b.category or set(a.colors) & set(b.colors):
                return True
    return False


@dataclass
class SettleReport:
    steps: int
    max_speed: float
    physics_cpu_s: float = 0.0  # process CPU seconds of the mj_step calls


def set_robot_observe(model, data) -> None:
    data.qpos[:7] = gen3.OBSERVE_QPOS
    data.qvel[:] = 0.0
    data.ctrl[:7] = gen3.OBSERVE_QPOS
    data.ctrl[7] = 0.0


def apply_placements(data, scene: CompiledScene, placements: Sequence[Placement]) -> None:
    for inst, placement in zip(scene.instances, placements, strict=True):
        data.qpos[inst.qpos_address : inst.qpos_address + 3] = placement.position
        data.qpos[inst.qpos_address + 3 : inst.qpos_address + 7] = placement.quat
        data.qvel[inst.qvel_address : inst.qvel_address + 6] = 0.0


def max_object_penetration(model, data, scene: CompiledScene) -> float:
    """Deepest interpenetration (m) between two different objects in the current contacts."""
    object_bodies = {inst.body_id for inst in scene.instances}
    deepest = 0.0
    for i in range(data.ncon):
        contact = data.contact[i]
        b1, b2 = model.geom_bodyid[contact.geom1], model.geom_bodyid[contact.geom2]
        if b1 != b2 and b1 in object_bodies and b2 in object_bodies:
            deepest = max(deepest, -float(contact.dist))
    return deepest


LAYOUTS = ("sparse", "packed")


def _object_speed(data, inst, point_speed: bool) -> float:
    velocity = data.qvel[inst.qvel_address : inst.qvel_address + 6]
    if not point_speed:
        return float(np.max(np.abs(velocity)))
    # Fastest point of the object: a box rocking at 0.01 rad/s in place moves its corners
    # by a fraction of a millimetre per second, which is at rest for any camera or gripper.
    linear, angular = np.linalg.norm(velocity[:3]), np.linalg.norm(velocity[3:])
    return float(linear + angular * inst.model.bounding_radius)


def settle(model, data, scene: CompiledScene, point_speed: bool = False) -> SettleReport:
    """Step until every object is at rest (or SETTLE_MAX_TIME passes). At rest: every
    velocity component under SETTLE_SPEED (m/s, rad/s), or with ``point_speed`` every point
    of the object slower than SETTLE_SPEED."""
    import mujoco

    check_every = max(1, round(0.05 / model.opt.timestep))
    max_steps = round(SETTLE_MAX_TIME / model.opt.timestep)
    steps, speed, physics_cpu = 0, float("inf"), 0.0
    while steps < max_steps:
        start = time.process_time()
        for _ in range(check_every):
            mujoco.mj_step(model, data)
        physics_cpu += time.process_time() - start
        steps += check_every
        speed = max((_object_speed(data, i, point_speed) for i in scene.instances), default=0.0)
        if speed < SETTLE_SPEED and steps >= 4 * check_every:
            break
    return SettleReport(steps, speed, physics_cpu)


def objects_on_table(data, scene: CompiledScene, arena: ArenaConfig) -> list[str]:
    """Problems with the settled layout (empty list when every object rests in the workspace)."""
    problems = []
    cx, cy = arena.workspace_center
    hx, hy = arena.workspace_half_size
    for inst in scene.instances:
        x, y, z = data.xpos[inst.body_id]
        if z < 0.0 or not np.isfinite(z):
            problems.append(f"{inst.instance} fell off the table")
        elif abs(x - cx) > hx + WORKSPACE_MARGIN or abs(y - cy) > hy + WORKSPACE_MARGIN:
            problems.append(f"{inst.instance} left the workspace ({x:.3f}, {y:.3f})")
    return problems


def build_layout(
    model,
    data,
    scene: CompiledScene,
    arena: ArenaConfig,
    rng: np.random.Generator,
    touching_probability: float,
    max_attempts: int = 20,
    layout: str = "sparse",
    footprints: str | None = None,
) -> tuple[list[Placement], SettleReport]:
    """Place the scene's objects without interpenetration and settle them at rest.

    ``sparse`` (the -v0 scenes): bounding discs kept apart, at rest when every velocity
    component is small. ``packed``: convex footprints kept apart (see ``sample_placements``),
    at rest when every point of every object is slow. ``footprints`` overrides the layout's
    (``circle`` for sparse, ``hull`` for packed).
    """
    import mujoco

    if footprints is None:
        footprints = "hull" if layout == "packed" else "circle"

    objects = [inst.model for inst in scene.instances]
    problems: list[str] = []
    for _ in range(max_attempts):
        try:
            placements = sample_placements(
                objects,
                arena,
                rng,
                touching_probability,
                graspable_poses_only=len(objects) == 1,
                footprints=footprints,
            )
        except SceneError as error:
            problems = [str(error)]
            continue
        # Reset only for a placement that fits (most attempts of a crowded scene do not).
        mujoco.mj_resetData(model, data)
        set_robot_observe(model, data)
        apply_placements(data, scene, placements)
        mujoco.mj_forward(model, data)
        if max_object_penetration(model, data, scene) > MAX_PENETRATION:
            problems = ["objects interpenetrate"]
            continue
        report = settle(model, data, scene, point_speed=layout == "packed")
        problems = objects_on_table(data, scene, arena)
        if report.max_speed >= SETTLE_SPEED:
            problems.append(f"objects still moving ({report.max_speed:.4f})")
        if not problems:
            return placements, report
    raise SceneError(f"no stable layout after {max_attempts} attempts: {'; '.join(problems)}")


def scene_object_infos(data, scene: CompiledScene) -> list[SceneObjectInfo]:
    return [
        SceneObjectInfo(
            inst.instance,
            inst.model.names,
            inst.model.category,
            inst.model.colors,
            tuple(float(v) for v in data.xpos[inst.body_id]),  # type: ignore[arg-type]
        )
        for inst in scene.instances
    ]


def choose_target(
    data, scene: CompiledScene, rng: np.random.Generator, candidates: Sequence[str]
) -> Instruction:
    """A target among ``candidates`` (instances) with an instruction that names it uniquely."""
    infos = scene_object_infos(data, scene)
    by_instance = {info.instance: info for info in infos}
    for index in rng.permutation(len(candidates)):
        target = by_instance[candidates[int(index)]]
        expression = choose_expression(target, infos, rng)
        if expression is not None:
            return make_instruction(expression, target.instance, rng)
    raise SceneError("no graspable object can be named uniquely in this scene")
