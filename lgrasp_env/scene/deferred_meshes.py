"""Visual meshes that only the renderer holds: a placeholder in the model, the mesh in GL.

Physics never touches an object's visual mesh (it has no contacts and no mass), yet in a
shared model of the scanned set the 23 visual meshes (16k vertices each) and their bounding
volume hierarchies are ~110 MB of the model's 120. The shared model therefore gets a
tetrahedron per visual mesh, its geom given the pose, size and bounds MuJoCo compiles for the
real mesh, and the renderer uploads each real mesh into its GL context from a throwaway model
that holds it at the same index (a binary copy in the cache after the first time), freed
right after. The GL buffers are those ``MjrContext``
would have made from the full model (the same compiled mesh, the same ``mjr_uploadMesh``),
so observations stay bit-identical. ``mj_ray`` is the one other reader of visual meshes (the
scanned objects' collision hulls are invisible to it): ``VisualMeshRays`` answers rays on such
a model with the real meshes, loaded one object at a time from a binary copy in the cache.

A consequence for users: ``env.unwrapped.builder.model``'s visual meshes are placeholders
collapsed to a point, so a ``mujoco.Renderer`` or ``mj_ray`` of their own sees no object
where it has a visual mesh (the collision hulls, group 3, are real); ``SceneRenderer`` with
the builder's ``deferred_meshes`` and ``builder.visual_mesh_rays`` see the scene as the env
does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lgrasp_env.scene.compiled_model_cache import binary_path, cached_model, file_digest
from lgrasp_env.scene.one_time_compile import compile_without_asset_cache, release_free_heap

# A 1 cm tetrahedron: a valid mesh for the compiler (positive volume); collapsed to a point
# after the compile (``restore_mesh_geoms``), so neither a camera nor a ray ever meets it.
PLACEHOLDER_VERTICES = (0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01)
PLACEHOLDER_FACES = (0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3)
# Texture coordinates too: the renderer maps a textured mesh by its own coordinates only when
# the model's mesh has some (else it projects the texture, which the real mesh never had).
PLACEHOLDER_TEXCOORDS = (0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0)
# What the compiler derives from a geom's mesh (its frame is the mesh's inertial frame).
MESH_GEOM_FIELDS = ("geom_pos", "geom_quat", "geom_size", "geom_aabb", "geom_rbound")


@dataclass(frozen=True)
class DeferredMesh:
    """Mesh ``index`` of a model, drawn by geom ``geom``, is a placeholder for ``path``."""

    index: int
    geom: int
    path: Path

    def __post_init__(self) -> None:
        if self.index < 0 or self.geom < 0:
            raise ValueError(
                f"DeferredMesh.index and .geom must be >= 0, got {self.index}, {self.geom}"
            )


def add_placeholder_mesh(spec, name: str) -> None:
    """Add the placeholder tetrahedron ``name`` to ``spec`` (a ``mujoco.MjSpec``)."""
    spec.add_mesh(
        name=name,
        uservert=list(PLACEHOLDER_VERTICES),
        userface=list(PLACEHOLDER_FACES),
        usertexcoord=list(PLACEHOLDER_TEXCOORDS),
    )


def single_mesh_model(path: Path, index: int = 0):
    """A model holding the mesh at ``path`` as mesh ``index`` (placeholders before it) and one
    static geom drawing it with an object visual geom's identity pose; loaded from a binary
    copy in the cache when one exists (about a millisecond, against ~0.05 s to parse a
    16k-vertex OBJ), else compiled and saved (``compiled_model_cache``)."""
    cached = binary_path("visual_meshes", f"{file_digest(path)}-at{index}")
    return cached_model(cached, lambda: _compile_single_mesh(path, index))


def _compile_single_mesh(path: Path, index: int):
    """The mesh at ``path`` as mesh ``index`` (placeholders before it) of a one-geom model."""
    import mujoco

    spec = mujoco.MjSpec()
    for i in range(index):
        add_placeholder_mesh(spec, f"before_{i}")
    spec.add_mesh(name="visual", file=str(path))
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_MESH, meshname="visual", contype=0, conaffinity=0
    )
    return compile_without_asset_cache(spec)


def restore_mesh_geoms(model, meshes: Sequence[DeferredMesh]) -> None:
    """Give each placeholder's geom in ``model`` the fields the real mesh compiles to, make
    the placeholder itself invisible to ``mj_ray`` (its vertices collapse to one point, so
    rays see the real mesh through ``VisualMeshRays`` only), then recompute what the compiler
    derives from geom bounds (``stat.center``, ``stat.extent``, which set the cameras' clip
    planes, ``stat.meansize``, rotational ``dof_length``)."""
    import mujoco

    if not meshes:
        return
    for mesh in meshes:
        _check_index(model, mesh)
        single = single_mesh_model(mesh.path, mesh.index)
        for field in MESH_GEOM_FIELDS:
            getattr(model, field)[mesh.geom] = getattr(single, field)[0]
        del single
        start = int(model.mesh_vertadr[mesh.index])
        model.mesh_vert[start : start + int(model.mesh_vertnum[mesh.index])] = 0.0
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)  # dof_length and the rest derived at qpos0
    set_statistics(model, data)
    release_free_heap()


def upload_deferred_meshes(model, context, meshes: Sequence[DeferredMesh]) -> None:
    """Upload each real mesh into ``context`` (an ``MjrContext`` of ``model`` whose GL context
    is current), one mesh in memory at a time."""
    import mujoco

    for mesh in meshes:
        _check_index(model, mesh)
        single = single_mesh_model(mesh.path, mesh.index)
        mujoco.mjr_uploadMesh(single, context, mesh.index)
        del single
    if meshes:
        release_free_heap()


def set_statistics(model, data) -> None:
    """``model.stat``'s center, extent and meansize as MuJoCo's compiler computes them from
    the bodies, joints, sites and geom bounds at qpos0 (``setStat``; mj_setConst does not
    redo them). ``tests/test_deferred_meshes.py`` checks the result against a compile."""
    import mujoco

    mujoco.mj_resetData(model, data)
    mujoco.mj_kinematics(model, data)
    points = [data.xpos[1:], data.xipos[1:], data.xanchor, data.site_xpos]
    lower = np.min([p.min(axis=0) for p in points if len(p)], axis=0)
    upper = np.max([p.max(axis=0) for p in points if len(p)], axis=0)
    radius = model.geom_rbound.copy()
    size = model.geom_size
    plane = (radius <= 0) & (model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
    finite = (size[:, 0] != 0) | (size[:, 1] != 0)
    radius[plane] = np.where(finite, np.maximum(size[:, 0], size[:, 1]) * 0.1, 1.0)[plane]
    radius[radius < 0] = 0.0  # (no height fields in this suite's scenes)
    if model.ngeom:
        lower = np.minimum(lower, (data.geom_xpos - radius[:, None]).min(axis=0))
        upper = np.maximum(upper, (data.geom_xpos + radius[:, None]).max(axis=0))
    # Body length: the farthest joint anchor (own or child's) or geom bound from its COM.
    body = np.zeros(model.nbody)
    for joint in range(model.njnt):
        child = int(model.jnt_bodyid[joint])
        for b in (child, int(model.body_parentid[child])):
            body[b] = max(body[b], _distance(data.xipos[b], data.xanchor[joint]))
    body[0] = 0.0
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        if b > 0 and model.geom_rbound[g] > 0:
            reach = model.geom_rbound[g] + _distance(data.xipos[b], data.geom_xpos[g])
            body[b] = max(body[b], reach)
    extent = 0.0
    if upper[0] > lower[0]:
        extent = max(1e-5, max(upper[0] - lower[0], max(upper[1] - lower[1], upper[2] - lower[2])))
    model.stat.center[:] = (lower + upper) * 0.5
    if model.nbody > 1:
        meansize = 0.0
        for b in range(1, model.nbody):  # summed in MuJoCo's order: the same rounding
            meansize += max(body[b], 1e-5) / (model.nbody - 1)
        model.stat.meansize = meansize
    if extent > 0.0:
        model.stat.extent = max(extent, 2 * model.stat.meansize)


def _distance(a, b) -> float:
    d = a - b
    return math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])


def _check_index(model, mesh: DeferredMesh) -> None:
    if mesh.index >= model.nmesh:
        raise ValueError(
            f"deferred mesh index {mesh.index} out of range: the model has {model.nmesh} "
            f"meshes (valid 0..{model.nmesh - 1})"
        )
    if mesh.geom >= model.ngeom or int(model.geom_dataid[mesh.geom]) != mesh.index:
        raise ValueError(
            f"deferred mesh {mesh.index}: geom {mesh.geom} does not draw it (the model has "
            f"{model.ngeom} geoms)"
        )
