"""The renderer's one-mesh and one-texture models come from binary copies after the first
compile: the same arrays, the same image, no OBJ parse or PNG decode at a later start-up."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from test_deferred_textures import overhead_view, textured_cube

from lgrasp_env.scene import deferred_meshes, deferred_textures
from lgrasp_env.scene.arena_config import ArenaConfig
from lgrasp_env.scene.compiled_model_cache import cached_model
from lgrasp_env.scene.scene_builder import SceneBuilder

SPHERE = '<mujoco><worldbody><geom size="0.1"/></worldbody></mujoco>'


def _counting_build(calls: list[int]):
    def build():
        calls.append(1)
        return mujoco.MjModel.from_xml_string(SPHERE)

    return build


def test_a_saved_model_loads_with_the_same_arrays_and_skips_the_build(tmp_path):
    calls: list[int] = []
    path = tmp_path / "models" / "sphere.mjb"
    first = cached_model(path, _counting_build(calls))
    second = cached_model(path, _counting_build(calls))
    assert calls == [1] and path.is_file()
    assert np.array_equal(first.geom_size, second.geom_size)
    assert np.array_equal(first.body_inertia, second.body_inertia)
    assert not list(path.parent.glob("*.tmp"))


def test_a_damaged_file_is_rebuilt_quietly(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)  # where MuJoCo would write MUJOCO_LOG.TXT
    calls: list[int] = []
    path = tmp_path / "sphere.mjb"
    path.write_bytes(b"not a MuJoCo binary")
    handler = mujoco.get_mju_user_warning()  # as in a process that has built no env yet
    mujoco.set_mju_user_warning(None)
    try:
        model = cached_model(path, _counting_build(calls))
    finally:
        mujoco.set_mju_user_warning(handler)
    assert calls == [1] and model.ngeom == 1
    assert mujoco.MjModel.from_binary_path(str(path)).ngeom == 1
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert "incomplete header" not in capfd.readouterr().out


def test_an_unwritable_cache_still_returns_the_model(tmp_path, capfd):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where the cache folder would be")
    model = cached_model(blocker / "sphere.mjb", _counting_build([]))
    assert model.ngeom == 1
    assert "Could not save" not in capfd.readouterr().out


def test_a_second_renderer_uploads_from_the_binaries(tmp_path, monkeypatch):
    monkeypatch.setenv("LGRASP_CACHE", str(tmp_path / "cache"))
    cubes = [textured_cube(tmp_path / n, n, seed) for seed, n in enumerate(("red", "blue"))]
    builder = SceneBuilder(ArenaConfig(), cubes, compile_per_episode=False)
    textures, meshes = builder.deferred_textures, builder.deferred_meshes
    assert textures and meshes
    first = overhead_view(builder.model, cubes[1].id, textures, meshes)
    names = {p.name for p in (tmp_path / "cache").rglob("*.mjb")}
    for item in (*textures, *meshes):
        assert any(f"-at{item.index}-" in n for n in names), (item, names)

    def no_compile(*args):
        raise AssertionError("compiled again instead of loading the cached binary")

    monkeypatch.setattr(deferred_meshes, "_compile_single_mesh", no_compile)
    monkeypatch.setattr(deferred_textures, "_compile_single_texture", no_compile)
    assert np.array_equal(overhead_view(builder.model, cubes[1].id, textures, meshes), first)


@pytest.mark.parametrize("index", [0, 3])
def test_a_mesh_model_holds_the_mesh_at_its_index(tmp_path, monkeypatch, index):
    monkeypatch.setenv("LGRASP_CACHE", str(tmp_path / "cache"))
    cube = textured_cube(tmp_path / "cube", "cube", 0)
    model = deferred_meshes.single_mesh_model(cube.visual.mesh_file, index)
    assert model.nmesh == index + 1 and int(model.geom_dataid[0]) == index
    assert int(model.mesh_vertnum[index]) > 4  # the cube, not a placeholder


def test_a_format_bump_retires_the_mesh_and_the_texture_binaries(tmp_path, monkeypatch):
    from lgrasp_env.scene import compiled_model_cache

    monkeypatch.setenv("LGRASP_CACHE", str(tmp_path / "cache"))
    cube = textured_cube(tmp_path / "cube", "cube", 0)
    texture = deferred_textures.DeferredTexture(1, cube.visual.texture_file, None)
    deferred_meshes.single_mesh_model(cube.visual.mesh_file, 2)
    deferred_textures.single_texture_model(texture)
    compiles: list[str] = []
    for module, name in ((deferred_meshes, "_compile_single_mesh"),
                         (deferred_textures, "_compile_single_texture")):  # fmt: skip
        original = getattr(module, name)

        def counted(*args, _original=original, _name=name):
            compiles.append(_name)
            return _original(*args)

        monkeypatch.setattr(module, name, counted)
    deferred_meshes.single_mesh_model(cube.visual.mesh_file, 2)
    deferred_textures.single_texture_model(texture)
    assert compiles == []  # both from their binaries
    monkeypatch.setattr(compiled_model_cache, "CACHE_FORMAT", compiled_model_cache.CACHE_FORMAT + 1)
    deferred_meshes.single_mesh_model(cube.visual.mesh_file, 2)
    deferred_textures.single_texture_model(texture)
    assert compiles == ["_compile_single_mesh", "_compile_single_texture"]
