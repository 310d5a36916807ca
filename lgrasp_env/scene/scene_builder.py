"""Build time: compile robot + arena + the objects into MjModels.

Small pools (the primitives, the scanned set) compile robot + arena + every object into
one MjModel, once. At episode time a scene *activates* some of those objects: they collide
and are placed on the table; the rest are parked far outside every camera, weightless and
without contacts (dm_control's build-time / episode-time split; ManiSkill's
reconfiguration without recompiling).

Large pools (``procedural``, thousands of objects) compile *per episode*: robot + arena +
only the episode's objects, from a kept MjSpec (~30 ms with MuJoCo's asset cache), so
memory and compile time do not grow with the pool (a shared model would need every object
built up front and thousands of hull meshes). Episode models pad their object meshes and
textures to fixed slot counts, so the renderer keeps its GL context and re-uploads only the
slots whose data changed. Measured (README, process CPU): a Single reset 0.112 s with
10,000 objects per episode against 0.099 s with 20 objects in one shared model; the compile
(~20 ms, mostly MuJoCo copying the robot's meshes out of its asset cache) is most of the gap.
"""

from __future__ import annotations

import gc
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lgrasp_env.objects.object_model import ObjectModel, add_object_to_body
from lgrasp_env.robots import kinova_gen3_constants as gen3
from lgrasp_env.scene.arena import add_arena
from lgrasp_env.scene.arena_config import ArenaConfig
from lgrasp_env.scene.deferred_meshes import (
    PLACEHOLDER_VERTICES,
    DeferredMesh,
    restore_mesh_geoms,
)
from lgrasp_env.scene.deferred_textures import DeferredTexture
from lgrasp_env.scene.one_time_compile import (
    compile_without_asset_cache,
    limit_malloc_arenas,
    release_free_heap,
)
from lgrasp_env.scene.visual_mesh_rays import VisualMeshRays

PARKING_ORIGIN = (6.0, 6.0, 0.5)  # far from the table and from every camera
PARKING_SPACING = 0.5
MAX_SHARED_POOL = 64  # pools above this compile per episode (see the module docstring)
BUILT_OBJECTS_KEPT = 512  # built ObjectModels kept in memory (a few kB each; files stay on disk)
# MuJoCo's process-wide asset cache (default 500 MB) keeps the processed meshes and decoded
# textures a per-episode compile read, so a compile that finds an object's there skips the
# mesh processing (~5 ms an object against under 1 ms). Measured: robot + arena 24.5 MB, then
# 0.24 MB per distinct procedural object (266 MB for a whole 1,000-object pool). This cap
# holds ~960 objects: 96 % of a 1,000 pool; full, one env of a 10,000 pool is 861 MB resident
# (972 MB as the fourth env of one process, README). Once full MuJoCo inserts
# nothing more (it evicts only when the cap is lowered): a larger pool keeps the first ~960
# objects drawn cached and reads the rest from disk. Per-episode builders lower the capacity
# to this (never raise it).
PER_EPISODE_ASSET_CACHE_BYTES = 256 * 2**20


@dataclass(frozen=True)
class ObjectInstance:
    """One object taking part in the current scene."""

    instance: str  # scene-local name: "obj0", "obj1", ...
    model: ObjectModel
    body_id: int
    qpos_address: int  # start of its free joint's 7 qpos (xyz + wxyz)
    qvel_address: int
    geom_ids: tuple[int, ...]  # collision geoms


@dataclass
class CompiledScene:
    model: object  # mujoco.MjModel, shared by every scene of the env
    instances: tuple[ObjectInstance, ...]
    # Ray casts that see the real visual meshes of a model holding placeholders (None: the
    # model holds them; cast with mj_ray directly).
    rays: VisualMeshRays | None = None

    def instance(self, name: str) -> ObjectInstance:
        for inst in self.instances:
            if inst.instance == name:
                return inst
        raise KeyError(f"no instance {name!r}; scene has {[i.instance for i in self.instances]}")


def parking_position(index: int) -> tuple[float, float, float]:
    x0, y0, z0 = PARKING_ORIGIN
    return (x0 + PARKING_SPACING * (index % 10), y0 + PARKING_SPACING * (index // 10), z0)


class SceneBuilder:
    """Compiles the env's model(s) and activates object subsets for episodes.

    ``materialize`` builds an object of the pool on first use (``ObjectSet.materialize``);
    ``compile_per_episode`` defaults to True for pools larger than ``MAX_SHARED_POOL`` or
    with a ``materialize`` hook. ``model`` is the current episode's model (before the first
    ``activate`` of a per-episode builder: robot + arena alone). The shared model's object
    textures are 1×1 placeholders and its visual meshes placeholders collapsed to a point,
    which a renderer replaces with the real ones and ray casts see through
    ``visual_mesh_rays`` (``deferred_textures``, ``deferred_meshes``; see
    ``scene.deferred_textures``, ``scene.deferred_meshes``); per-episode models hold them.
    """

    def __init__(
        self,
        arena: ArenaConfig,
        objects: Sequence[ObjectModel],
        materialize: Callable[[ObjectModel], ObjectModel] | None = None,
        compile_per_episode: bool | None = None,
        max_texture_size: int | None = None,
    ):
        from lgrasp_env.robots.kinova_gen3 import build_robot_spec

        self.arena = arena
        self.objects = tuple(objects)
        self.max_texture_size = max_texture_size  # None: textures at their own size
        if compile_per_episode is None:
            compile_per_episode = materialize is not None or len(self.objects) > MAX_SHARED_POOL
        self.compile_per_episode = compile_per_episode
        self._materialize = materialize or (lambda obj: obj)
        self._built: OrderedDict[str, tuple[ObjectModel, ObjectModel]] = OrderedDict()
        if compile_per_episode:
            limit_malloc_arenas()  # before the first compile starts MuJoCo's threads
        spec = build_robot_spec()
        add_arena(spec, arena)
        robot_spec = spec.copy()
        self._add_keyframes(robot_spec, 0)
        self.robot_model = robot_spec.compile()  # robot + arena only: the IK model
        if compile_per_episode:
            _cap_asset_cache(PER_EPISODE_ASSET_CACHE_BYTES)
            self._base_spec = spec
            self.model = robot_spec.compile()
            # No compiled spec is kept: it holds copies of every mesh it compiled (~25 MB
            # for the robot's alone) and is never compiled again.
            self.spec = None
            self._base_counts = (self.model.ngeom, self.model.nlight, self.model.ncam)
            # Episode models pad their object meshes and textures to fixed slot counts, so
            # consecutive models have the same asset layout and a renderer can re-upload
            # just the object slots instead of building a new GL context.
            self.fixed_assets = (self.model.nmesh, self.model.ntex)
            self._mesh_slots, self._texture_slots = 64, 8
            self.deferred_textures: tuple[DeferredTexture, ...] = ()
            self.deferred_meshes: tuple[DeferredMesh, ...] = ()
            self.visual_mesh_rays: VisualMeshRays | None = None
            return
        self.fixed_assets = None  # one model: nothing is re-uploaded
        if materialize is not None:
            self.objects = tuple(self._materialize(o) for o in self.objects)
        body = None
        for index, obj in enumerate(self.objects):
            body = spec.worldbody.add_body(
                name=f"object/{obj.id}", pos=list(parking_position(index))
            )
            body.add_freejoint(name=f"object/{obj.id}/joint")
            add_object_to_body(
                spec, body, obj, f"object/{obj.id}/", self.max_texture_size, True, True
            )
        self._add_keyframes(spec, len(self.objects))
        self.model = compile_without_asset_cache(spec)
        # The textures are 1x1 placeholders here; the renderer uploads the images itself.
        self.deferred_textures = tuple(
            DeferredTexture(
                self.model.texture(f"object/{obj.id}/texture").id,
                Path(obj.visual.texture_file),
                self.max_texture_size,
            )
            for obj in self.objects
            if obj.visual.texture_file is not None
        )
        # So are the visual meshes; their geoms get the real meshes' compiled pose and bounds.
        self.deferred_meshes = tuple(
            DeferredMesh(
                self.model.mesh(f"object/{obj.id}/visual").id,
                self.model.geom(f"object/{obj.id}/visual").id,
                Path(obj.visual.mesh_file),
            )
            for obj in self.objects
            if obj.visual.mesh_file is not None
        )
        restore_mesh_geoms(self.model, self.deferred_meshes)
        self.visual_mesh_rays = (
            VisualMeshRays(self.deferred_meshes) if self.deferred_meshes else None
        )
        # The spec is not kept: its decoded meshes and textures would double the model's
        # memory (~200 MB for the scanned set), and a shared model is never recompiled.
        self.spec = None
        del spec, robot_spec, body
        gc.collect()  # the spec is in reference cycles with its element wrappers
        release_free_heap()
        model = self.model
        self._body = {}
        self._object = {obj.id: obj for obj in self.objects}
        self._joint_qpos, self._joint_dof, self._geoms = {}, {}, {}
        for obj in self.objects:
            body_id = model.body(f"object/{obj.id}").id
            joint_id = model.joint(f"object/{obj.id}/joint").id
            self._body[obj.id] = body_id
            self._joint_qpos[obj.id] = int(model.jnt_qposadr[joint_id])
            self._joint_dof[obj.id] = int(model.jnt_dofadr[joint_id])
            self._geoms[obj.id] = tuple(
                g
                for g in range(model.ngeom)
                if model.geom_bodyid[g] == body_id and model.geom_contype[g] != 0
            )
        self._nominal_contype = model.geom_contype.copy()
        self._nominal_conaffinity = model.geom_conaffinity.copy()

    @staticmethod
    def _add_keyframes(spec, n_objects: int) -> None:
        gripper_zeros = [0.0] * 8
        for name, arm in (("observe", gen3.OBSERVE_QPOS), ("home", gen3.HOME_QPOS)):
            qpos = [*arm, *gripper_zeros]
            for i in range(n_objects):
                qpos += [*parking_position(i), 1.0, 0.0, 0.0, 0.0]
            spec.add_key(name=name, qpos=qpos, ctrl=[*arm, 0.0])

    def activate(self, objects: Sequence[ObjectModel], data) -> CompiledScene:
        """Make ``objects`` the scene: enable their contacts and gravity, park the rest.

        A per-episode builder compiles a new model instead (``data`` is then unused: the
        caller needs an ``MjData`` of ``scene.model``); the instances carry built objects.
        """
        if self.compile_per_episode:
            return self._compile_episode(objects)
        model = self.model
        active = {o.id for o in objects}
        for index, obj in enumerate(self.objects):
            geoms = list(self._geoms[obj.id])
            body = self._body[obj.id]
            if obj.id in active:
                model.geom_contype[geoms] = self._nominal_contype[geoms]
                model.geom_conaffinity[geoms] = self._nominal_conaffinity[geoms]
                model.body_gravcomp[body] = 0.0
            else:
                model.geom_contype[geoms] = 0
                model.geom_conaffinity[geoms] = 0
                model.body_gravcomp[body] = 1.0
                address = self._joint_qpos[obj.id]
                data.qpos[address : address + 3] = parking_position(index)
                data.qpos[address + 3 : address + 7] = (1.0, 0.0, 0.0, 0.0)
                data.qvel[self._joint_dof[obj.id] : self._joint_dof[obj.id] + 6] = 0.0
        # The instances carry the builder's objects: for a set built at first use these are
        # the built ones (validated grasps, measured resting pose), not the pool's drafts.
        instances = tuple(
            ObjectInstance(
                f"obj{i}",
                self._object[obj.id],
                self._body[obj.id],
                self._joint_qpos[obj.id],
                self._joint_dof[obj.id],
                self._geoms[obj.id],
            )
            for i, obj in enumerate(objects)
        )
        return CompiledScene(model, instances, self.visual_mesh_rays)

    def _compile_episode(self, objects: Sequence[ObjectModel]) -> CompiledScene:
        built = [self._built_object(o) for o in objects]
        spec = self._base_spec.copy()
        for index, obj in enumerate(built):
            body = spec.worldbody.add_body(
                name=f"object/{obj.id}", pos=list(parking_position(index))
            )
            body.add_freejoint(name=f"object/{obj.id}/joint")
            add_object_to_body(spec, body, obj, f"object/{obj.id}/", self.max_texture_size)
        self._add_keyframes(spec, len(built))
        self._pad_asset_slots(spec)
        model = spec.compile()
        # Appearance randomisation was drawn on the previous model: carry it over (the
        # robot's and arena's geoms, lights and cameras come first, with the same ids).
        previous, (ngeom, nlight, ncam) = self.model, self._base_counts
        model.geom_matid[:ngeom] = previous.geom_matid[:ngeom]
        model.geom_rgba[:ngeom] = previous.geom_rgba[:ngeom]
        for name in ("light_pos", "light_dir", "light_diffuse"):
            getattr(model, name)[:nlight] = getattr(previous, name)[:nlight]
        for name in ("cam_pos", "cam_quat"):
            getattr(model, name)[:ncam] = getattr(previous, name)[:ncam]
        self.model = model
        instances = []
        for i, obj in enumerate(built):
            body_id = model.body(f"object/{obj.id}").id
            joint_id = model.joint(f"object/{obj.id}/joint").id
            geoms = tuple(
                g
                for g in range(model.ngeom)
                if model.geom_bodyid[g] == body_id and model.geom_contype[g] != 0
            )
            instances.append(
                ObjectInstance(
                    f"obj{i}",
                    obj,
                    body_id,
                    int(model.jnt_qposadr[joint_id]),
                    int(model.jnt_dofadr[joint_id]),
                    geoms,
                )
            )
        return CompiledScene(model, tuple(instances))

    def _built_object(self, obj: ObjectModel) -> ObjectModel:
        """``materialize(obj)``, kept for the last ``BUILT_OBJECTS_KEPT`` objects drawn (a
        cache hit still reads and parses its ``model.json``: ~2 ms an object)."""
        built = self._built.pop(obj.id, None)
        if built is None or built[0] is not obj:
            built = (obj, self._materialize(obj))
        self._built[obj.id] = built  # most recently used last
        while len(self._built) > BUILT_OBJECTS_KEPT:
            self._built.popitem(last=False)
        return built[1]

    def _pad_asset_slots(self, spec) -> None:
        """Unused placeholder meshes and textures up to the slot counts (grown as needed)."""
        import mujoco

        base_meshes, base_textures = self.fixed_assets
        meshes, textures = len(spec.meshes) - base_meshes, len(spec.textures) - base_textures
        self._mesh_slots = max(self._mesh_slots, -(-meshes // 64) * 64)
        self._texture_slots = max(self._texture_slots, -(-textures // 8) * 8)
        for i in range(self._mesh_slots - meshes):
            spec.add_mesh(name=f"slot/mesh_{i}", uservert=list(PLACEHOLDER_VERTICES))
        for i in range(self._texture_slots - textures):
            spec.add_texture(
                name=f"slot/texture_{i}",
                type=mujoco.mjtTexture.mjTEXTURE_2D,
                builtin=mujoco.mjtBuiltin.mjBUILTIN_FLAT,
                width=8,
                height=8,
            )


def _cap_asset_cache(capacity: int) -> None:
    """Lower MuJoCo's asset-cache capacity to ``capacity`` bytes if it is larger."""
    import mujoco

    cache = mujoco.mj_getCache()
    if mujoco.mj_getCacheCapacity(cache) > capacity:
        mujoco.mj_setCacheCapacity(cache, capacity)


def object_positions(data, scene: CompiledScene) -> np.ndarray:
    """(N, 3) world positions of the scene's object bodies."""
    return np.array([data.xpos[inst.body_id] for inst in scene.instances]).reshape(-1, 3)
