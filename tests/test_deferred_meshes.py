"""A shared model's visual meshes are placeholders; their geoms, the model statistics and the
rendered observation are what a model holding the real meshes compiles and draws."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from test_deferred_textures import HALF, overhead_view, textured_cube

from lgrasp_env.objects import object_model
from lgrasp_env.scene import scene_builder
from lgrasp_env.scene.arena_config import ArenaConfig
from lgrasp_env.scene.deferred_meshes import (
    MESH_GEOM_FIELDS,
    DeferredMesh,
    set_statistics,
    upload_deferred_meshes,
)
from lgrasp_env.scene.scene_builder import SceneBuilder
from lgrasp_env.scene.scene_renderer import SceneRenderer
from lgrasp_env.scene.visual_mesh_rays import VisualMeshRays

STATISTICS = ("center", "extent", "meansize", "meanmass", "meaninertia")


@pytest.fixture(scope="module")
def cubes(tmp_path_factory):
    root = tmp_path_factory.mktemp("mesh_cubes")
    return [textured_cube(root / n, n, seed) for seed, n in enumerate(("green", "grey"))]


def _with_real_meshes(spec, body, obj, prefix, max_texture_size=None, texture=False, mesh=False):
    object_model.add_object_to_body(spec, body, obj, prefix, max_texture_size, texture, False)


@pytest.fixture(scope="module")
def builders(cubes):
    shared = SceneBuilder(ArenaConfig(), cubes, compile_per_episode=False)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(scene_builder, "add_object_to_body", _with_real_meshes)
        patch.setattr(scene_builder, "restore_mesh_geoms", lambda model, meshes: None)
        patch.setattr(scene_builder, "VisualMeshRays", lambda meshes: None)
        reference = SceneBuilder(ArenaConfig(), cubes, compile_per_episode=False)
    return shared, reference


def test_visual_meshes_are_placeholders_with_the_real_geoms(builders):
    shared, reference = builders
    assert [m.path.name for m in shared.deferred_meshes] == ["cube.obj", "cube.obj"]
    for mesh in shared.deferred_meshes:
        assert shared.model.mesh_vertnum[mesh.index] == 4
        assert reference.model.mesh_vertnum[mesh.index] == 24
        for field in MESH_GEOM_FIELDS:
            np.testing.assert_array_equal(
                getattr(shared.model, field)[mesh.geom], getattr(reference.model, field)[mesh.geom]
            )
    # Everything the compiler derives from geom bounds, bit for bit.
    np.testing.assert_array_equal(shared.model.dof_length, reference.model.dof_length)
    for name in STATISTICS:
        assert np.array_equal(getattr(shared.model.stat, name), getattr(reference.model.stat, name))


def test_statistics_match_the_compiler(builders):
    _, reference = builders
    model = reference.model
    compiled = {name: np.copy(getattr(model.stat, name)) for name in STATISTICS}
    model.stat.center[:] = 0.0
    model.stat.extent = model.stat.meansize = 1.0
    set_statistics(model, mujoco.MjData(model))
    for name, value in compiled.items():
        assert np.array_equal(getattr(model.stat, name), value), name


def test_observation_is_bit_identical_and_needs_the_upload(builders, cubes):
    shared, reference = builders
    textures = shared.deferred_textures
    for cube in cubes:
        expected = overhead_view(reference.model, cube.id, reference.deferred_textures)
        view = overhead_view(shared.model, cube.id, textures, shared.deferred_meshes)
        assert np.array_equal(view, expected)
        # Without the upload the placeholder (1 cm) is drawn: the test sees the mesh.
        assert not np.array_equal(overhead_view(shared.model, cube.id, textures), expected)


def _place_cubes(model, cubes) -> object:
    """MjData of ``model`` with the cubes side by side on the workspace, one tilted."""
    data = mujoco.MjData(model)
    for i, cube in enumerate(cubes):
        address = model.jnt_qposadr[model.joint(f"object/{cube.id}/joint").id]
        quat = (1.0, 0.0, 0.0, 0.0) if i == 0 else (0.92388, 0.38268, 0.0, 0.0)
        data.qpos[address : address + 7] = (0.45 + 0.1 * i, 0.02 * i, HALF, *quat)
    mujoco.mj_forward(model, data)
    return data


@pytest.mark.parametrize("capacity", [1, 8])
def test_rays_see_the_real_meshes(builders, cubes, capacity):
    """mj_ray on the model holding the meshes, and VisualMeshRays on the placeholder model:
    the same distance and geom for every ray (the cubes' collision boxes are transparent,
    so every object hit is a visual mesh)."""
    shared, reference = builders
    rays = VisualMeshRays(shared.deferred_meshes, capacity=capacity)
    data, reference_data = _place_cubes(shared.model, cubes), _place_cubes(reference.model, cubes)
    rng = np.random.default_rng(0)
    starts = np.column_stack([rng.uniform(0.38, 0.62, 300), rng.uniform(-0.08, 0.1, 300)])
    starts = np.column_stack([starts, np.full(300, 0.5)])
    object_hits = 0
    for direction in ([0.0, 0.0, -1.0], [0.3, -0.2, -1.0]):
        direction = np.array(direction)
        distances, geoms = rays.cast_many(shared.model, data, starts, direction)
        for k, start in enumerate(starts):
            geom = np.array([-1], dtype=np.int32)
            expected = mujoco.mj_ray(
                reference.model, reference_data, start, direction, None, 1, -1, geom
            )
            assert (distances[k], geoms[k]) == (expected, geom[0])
            object_hits += int(reference.model.geom_bodyid[geom[0]] > 0) if geom[0] >= 0 else 0
        assert rays.cast(shared.model, data, starts[0], direction) == (distances[0], geoms[0])
    assert object_hits > 100
    # Without the real meshes (the placeholders alone) the objects are not hit at all.
    geom = np.array([-1], dtype=np.int32)
    hit = [
        mujoco.mj_ray(shared.model, data, s, np.array([0.0, 0.0, -1.0]), None, 1, -1, geom) >= 0
        and shared.model.geom_bodyid[geom[0]] > 0
        for s in starts
    ]
    assert not any(hit)
    with pytest.raises(ValueError, match="capacity must be >= 1"):
        VisualMeshRays(shared.deferred_meshes, capacity=0)


def test_scanned_env_is_unchanged(monkeypatch):
    """The scanned set through the env: images, instruction, every candidate's clearance
    (ray casts), the oracle's outcome and the final state as with the real meshes."""
    import gymnasium as gym

    import lgrasp_env  # noqa: F401
    from policies.oracle_policy import OraclePolicy

    def episode():
        env = gym.make("LangGrasp-Cluttered-v0", object_set="scanned")
        try:
            obs, _ = env.reset(seed=3)
            unwrapped = env.unwrapped
            clear = {k: [c.clear for c in v] for k, v in unwrapped.candidates.items()}
            policy = OraclePolicy()
            policy.reset(env)
            _, _, _, _, info = env.step(policy.act(obs))
            model_mb = mujoco.mj_sizeModel(unwrapped.builder.model) / 2**20
            return obs, clear, info["failure_reason"], unwrapped.data.qpos.copy(), model_mb
        finally:
            env.close()

    obs, clear, reason, qpos, model_mb = episode()
    monkeypatch.setattr(scene_builder, "add_object_to_body", _with_real_meshes)
    monkeypatch.setattr(scene_builder, "restore_mesh_geoms", lambda model, meshes: None)
    monkeypatch.setattr(scene_builder, "VisualMeshRays", lambda meshes: None)
    ref_obs, ref_clear, ref_reason, ref_qpos, ref_model_mb = episode()
    for key in ("rgb", "depth"):
        assert np.array_equal(obs[key], ref_obs[key]), key
    assert obs["instruction"] == ref_obs["instruction"]
    assert clear == ref_clear and sum(map(sum, clear.values())) > 0
    assert reason == ref_reason
    np.testing.assert_array_equal(qpos, ref_qpos)
    assert model_mb < ref_model_mb / 2  # the point of it: 120 MB -> ~32 MB here


def test_bad_deferred_meshes_are_named(builders):
    with pytest.raises(ValueError, match="must be >= 0"):
        DeferredMesh(-1, 0, Path("unused.obj"))
    shared, _ = builders
    model = shared.model
    renderer = SceneRenderer(model, 32, 32)
    try:
        with pytest.raises(ValueError, match=f"index {model.nmesh} out of range"):
            upload_deferred_meshes(model, renderer._context, [DeferredMesh(model.nmesh, 0, Path())])
        mesh = shared.deferred_meshes[0]
        with pytest.raises(ValueError, match=f"geom {mesh.geom + 1} does not draw it"):
            upload_deferred_meshes(
                model, renderer._context, [DeferredMesh(mesh.index, mesh.geom + 1, mesh.path)]
            )
    finally:
        renderer.close()
