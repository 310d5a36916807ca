"""A shared model's visual meshes are placeholders; their geoms, the model statistics and the
rendered observation are what a model holding the real meshes compiles and draws."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from test_deferred_textures import overhead_view, textured_cube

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


def test_scanned_env_draws_as_before(monkeypatch):
    """The scanned set through the env: observations and outcomes as with the real meshes."""
    import gymnasium as gym

    import lgrasp_env  # noqa: F401
    from policies.oracle_policy import OraclePolicy

    def episode():
        env = gym.make("LangGrasp-Single-v0", object_set="scanned")
        try:
            obs, _ = env.reset(seed=3)
            policy = OraclePolicy()
            policy.reset(env)
            _, _, _, _, info = env.step(policy.act(obs))
            model_mb = mujoco.mj_sizeModel(env.unwrapped.builder.model) / 2**20
            return obs, info["failure_reason"], env.unwrapped.data.qpos.copy(), model_mb
        finally:
            env.close()

    obs, reason, qpos, model_mb = episode()
    monkeypatch.setattr(scene_builder, "add_object_to_body", _with_real_meshes)
    monkeypatch.setattr(scene_builder, "restore_mesh_geoms", lambda model, meshes: None)
    ref_obs, ref_reason, ref_qpos, ref_model_mb = episode()
    assert np.array_equal(obs["rgb"], ref_obs["rgb"])
    assert np.array_equal(obs["depth"], ref_obs["depth"])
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
