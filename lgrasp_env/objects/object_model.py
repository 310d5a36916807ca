"""ObjectModel: the interface every object set produces, and how one is added to an MjSpec.

All geometry is expressed in the *object frame*: the frame of the body that carries the
object's free joint. Ground-truth grasps live in that frame too, so a scene can move them
into the world with the body pose and project them into the camera.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Literal

import numpy as np

PrimitiveType = Literal["box", "cylinder", "sphere", "capsule", "ellipsoid", "mesh"]

# Geom groups, following menagerie: visual geoms in 2, collision geoms in 3.
VISUAL_GROUP = 2
COLLISION_GROUP = 3


@dataclass(frozen=True)
class GraspLabel:
    """One antipodal ground-truth grasp in the object frame.

    ``center`` is the midpoint between the two contacts (m), ``axis`` the unit closing axis
    (contact 1 → contact 2), ``opening`` the contact distance (m), ``jaw_height`` the extent
    of the finger pads across the closing axis used for the image rectangle (m).
    """

    center: tuple[float, float, float]
    axis: tuple[float, float, float]
    opening: float
    jaw_height: float = 0.02
    quality: float = 1.0


@dataclass(frozen=True)
class RestingPose:
    """A stable way for the object to lie on the table, with the grasps valid in it.

    ``quat`` (wxyz) rotates the object frame into a table-aligned frame (a random yaw about
    world z is applied on top at reset); ``height`` is the height of the object-frame origin
    above the table surface in that pose; ``probability`` weights sampling.
    """

    quat: tuple[float, float, float, float]
    height: float
    probability: float = 1.0
    grasps: tuple[GraspLabel, ...] = ()


@dataclass(frozen=True)
class CollisionGeom:
    """A collision geom in the object frame. ``size`` follows MuJoCo's per-type meaning."""

    type: PrimitiveType
    size: tuple[float, ...] = (0.0, 0.0, 0.0)
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    mesh_file: Path | None = None  # for type == "mesh": a convex hull (OBJ/STL), metres
    volume: float | None = None  # m^3; required for meshes, computed for primitives

    def geom_volume(self) -> float:
        """Volume used to split the object's mass across its geoms."""
        if self.volume is not None:
            return self.volume
        s = self.size
        if self.type == "box":
            return 8.0 * s[0] * s[1] * s[2]
        if self.type == "cylinder":
            return np.pi * s[0] ** 2 * 2.0 * s[1]
        if self.type == "sphere":
            return 4.0 / 3.0 * np.pi * s[0] ** 3
        if self.type == "capsule":
            return np.pi * s[0] ** 2 * 2.0 * s[1] + 4.0 / 3.0 * np.pi * s[0] ** 3
        if self.type == "ellipsoid":
            return 4.0 / 3.0 * np.pi * s[0] * s[1] * s[2]
        raise ValueError(f"collision geom of type {self.type!r} needs an explicit volume")


@dataclass(frozen=True)
class VisualSpec:
    """How the object looks: the collision primitives in a colour, or a textured mesh."""

    rgba: tuple[float, float, float, float] = (0.6, 0.6, 0.6, 1.0)
    mesh_file: Path | None = None  # textured visual mesh (OBJ with UVs), object frame
    texture_file: Path | None = None  # PNG applied through the mesh's UVs


@dataclass(frozen=True)
class ObjectModel:
    """Everything the env needs to know about one object."""

    id: str
    name: str
    category: str
    colors: tuple[str, ...]
    collision: tuple[CollisionGeom, ...]
    resting_poses: tuple[RestingPose, ...]
    mass: float
    visual: VisualSpec = field(default_factory=VisualSpec)
    synonyms: tuple[str, ...] = ()
    # Sliding, torsional, rolling. The torsional term stands in for the silicone pads'
    # contact patch (~2 cm): with point contacts alone, objects pivot out of the grasp.
    friction: tuple[float, float, float] = (1.0, 0.02, 0.0001)
    condim: int = 4  # 6 adds rolling friction (spheres would otherwise roll away)
    extent: tuple[float, float, float] = (0.0, 0.0, 0.0)  # axis-aligned size in object frame (m)
    source: str = ""

    @cached_property  # read for every pool object at every reset: pools reach 10,000
    def graspable(self) -> bool:
        """Whether any resting pose has a ground-truth grasp (else: clutter only)."""
        return any(pose.grasps for pose in self.resting_poses)

    @property
    def names(self) -> tuple[str, ...]:
        """Name first, then synonyms: everything an instruction may call it."""
        return (self.name, *self.synonyms)

    @property
    def bounding_radius(self) -> float:
        """Radius of a sphere about the object origin that contains it (for placement)."""
        return float(np.linalg.norm(np.asarray(self.extent)) / 2)


def add_object_to_body(
    spec,
    body,
    obj: ObjectModel,
    prefix: str,
    max_texture_size: int | None = None,
    placeholder_texture: bool = False,
    placeholder_mesh: bool = False,
) -> None:
    """Add ``obj``'s assets and geoms to ``body`` of ``spec`` (a ``mujoco.MjSpec``).

    Asset and geom names are prefixed with ``prefix`` so several instances can coexist.
    ``max_texture_size`` caps the texture's sides (see ``texture_loading``; None: as is).
    ``placeholder_texture``: a 1×1 texture named ``{prefix}texture`` stands in for the image,
    which the renderer uploads itself (``scene.deferred_textures``). ``placeholder_mesh``: the
    visual mesh ``{prefix}visual`` is a placeholder too (``scene.deferred_meshes``).
    """
    import mujoco

    from lgrasp_env.objects.texture_loading import add_texture

    body.mass = 0.0
    mesh_visual = obj.visual.mesh_file is not None
    material_name = f"{prefix}material"
    material = spec.add_material(name=material_name, rgba=list(obj.visual.rgba))
    if obj.visual.texture_file is not None:
        texture_name = f"{prefix}texture"
        if placeholder_texture:
            from lgrasp_env.scene.deferred_textures import add_placeholder_texture

            add_placeholder_texture(spec, texture_name)
        else:
            add_texture(spec, texture_name, Path(obj.visual.texture_file), max_texture_size)
        material.rgba = [1.0, 1.0, 1.0, 1.0]
        material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = texture_name

    volumes = [geom.geom_volume() for geom in obj.collision]
    total_volume = sum(volumes)
    for index, geom in enumerate(obj.collision):
        g = body.add_geom(
            name=f"{prefix}collision_{index}",
            pos=list(geom.pos),
            quat=list(geom.quat),
            friction=list(obj.friction),
            group=COLLISION_GROUP,
            condim=obj.condim,
            priority=1,
        )
        if geom.type == "mesh":
            if geom.mesh_file is None:
                raise ValueError(f"{obj.id}: collision geom {index} is a mesh without mesh_file")
            mesh_name = f"{prefix}hull_{index}"
            spec.add_mesh(name=mesh_name, file=str(geom.mesh_file))
            g.type = mujoco.mjtGeom.mjGEOM_MESH
            g.meshname = mesh_name
        else:
            g.type = getattr(mujoco.mjtGeom, f"mjGEOM_{geom.type.upper()}")
            g.size = list(geom.size) + [0.0] * (3 - len(geom.size))
        if mesh_visual:
            # Collision hulls stay invisible; the textured mesh is drawn instead.
            g.rgba = [0.5, 0.5, 0.5, 0.0]
        else:
            g.material = material_name
            g.group = VISUAL_GROUP  # visible to the camera; still collides
        # Mass split by volume, so the centre of mass follows the geometry.
        g.mass = obj.mass * volumes[index] / total_volume

    if mesh_visual:
        visual_mesh_name = f"{prefix}visual"
        if placeholder_mesh:
            from lgrasp_env.scene.deferred_meshes import add_placeholder_mesh

            add_placeholder_mesh(spec, visual_mesh_name)
        else:
            spec.add_mesh(name=visual_mesh_name, file=str(obj.visual.mesh_file))
        body.add_geom(
            name=f"{prefix}visual",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=visual_mesh_name,
            material=material_name,
            contype=0,
            conaffinity=0,
            group=VISUAL_GROUP,
            density=0.0,
            mass=0.0,
        )


def without_grasps_wider_than(obj: ObjectModel, max_opening: float) -> ObjectModel:
    """A copy keeping only grasps the gripper can open around with room to spare; an object
    left without any becomes clutter-only (``graspable`` False)."""
    from dataclasses import replace

    poses = tuple(
        replace(pose, grasps=tuple(g for g in pose.grasps if g.opening <= max_opening))
        for pose in obj.resting_poses
    )
    return replace(obj, resting_poses=poses)
