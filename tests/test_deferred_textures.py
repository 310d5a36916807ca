"""A shared model's object textures are 1×1 placeholders; the renderer uploads the images, and
the observation is bit-identical to one rendered from a model that holds them."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from PIL import Image

from lgrasp_env.objects import object_model
from lgrasp_env.objects.object_model import CollisionGeom, ObjectModel, VisualSpec
from lgrasp_env.scene import scene_builder
from lgrasp_env.scene.arena_config import ArenaConfig
from lgrasp_env.scene.deferred_textures import DeferredTexture, upload_deferred_textures
from lgrasp_env.scene.scene_builder import SceneBuilder
from lgrasp_env.scene.scene_renderer import SceneRenderer

HALF = 0.04  # m: a 8 cm cube, big in the overhead view


def textured_cube(folder: Path, name: str, seed: int) -> ObjectModel:
    """A cube with per-face UVs and a random 64² texture (so a missing image shows)."""
    folder.mkdir(parents=True)
    rng = np.random.default_rng(seed)
    Image.fromarray(rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)).save(folder / "t.png")
    lines, faces = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = [a for a in range(3) if a != axis]
            base = len(lines) // 2 + 1
            for cu, cv, tu, tv in ((-1, -1, 0, 0), (1, -1, 1, 0), (1, 1, 1, 1), (-1, 1, 0, 1)):
                p = np.zeros(3)
                p[axis], p[u], p[v] = sign * HALF, cu * HALF, cv * HALF
                lines += [f"v {p[0]} {p[1]} {p[2]}", f"vt {tu} {tv}"]
            quad = [base, base + 1, base + 2, base + 3]
            outward = (sign > 0) == (axis != 1)  # (u, v) order flips the winding for y
            a, b, c, d = quad if outward else quad[::-1]
            faces += [(a, b, c), (a, c, d)]
    lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in faces]
    (folder / "cube.obj").write_text("\n".join(lines) + "\n")
    return ObjectModel(
        id=name,
        name=f"{name} cube",
        category="box",
        colors=("multicoloured",),
        collision=(CollisionGeom("box", (HALF, HALF, HALF)),),
        resting_poses=(),
        mass=0.1,
        visual=VisualSpec(mesh_file=folder / "cube.obj", texture_file=folder / "t.png"),
    )


def overhead_view(model, object_id: str, deferred=(), meshes=()) -> np.ndarray:
    """RGB of the overhead camera with ``object_id`` on the workspace centre."""
    data = mujoco.MjData(model)
    address = model.jnt_qposadr[model.joint(f"object/{object_id}/joint").id]
    data.qpos[address : address + 7] = (0.5, 0.0, HALF, 1.0, 0.0, 0.0, 0.0)
    mujoco.mj_forward(model, data)
    renderer = SceneRenderer(model, 96, 96, deferred_textures=deferred, deferred_meshes=meshes)
    try:
        return renderer.rgbd(data, "overhead")[0]
    finally:
        renderer.close()


@pytest.fixture(scope="module")
def cubes(tmp_path_factory):
    root = tmp_path_factory.mktemp("cubes")
    return [textured_cube(root / n, n, seed) for seed, n in enumerate(("red", "blue"))]


def test_shared_model_holds_placeholders_and_renders_the_images(cubes, monkeypatch):
    builder = SceneBuilder(ArenaConfig(), cubes, compile_per_episode=False)
    deferred = builder.deferred_textures
    assert [t.path.name for t in deferred] == ["t.png", "t.png"]
    for texture in deferred:
        assert builder.model.tex_width[texture.index] == 1
        assert builder.model.tex_height[texture.index] == 1

    # The same scene compiled with its textures in the model: what -v0 rendered before.
    def with_images(spec, body, obj, prefix, max_texture_size=None, texture=False, mesh=False):
        object_model.add_object_to_body(spec, body, obj, prefix, max_texture_size, False, mesh)

    monkeypatch.setattr(scene_builder, "add_object_to_body", with_images)
    reference = SceneBuilder(ArenaConfig(), cubes, compile_per_episode=False)
    assert reference.model.tex_width[deferred[1].index] == 64

    for cube in cubes:
        expected = overhead_view(reference.model, cube.id, meshes=reference.deferred_meshes)
        meshes = builder.deferred_meshes
        assert np.array_equal(overhead_view(builder.model, cube.id, deferred, meshes), expected)
        # Without the upload the cube is drawn white: the test sees the texture.
        assert not np.array_equal(overhead_view(builder.model, cube.id, (), meshes), expected)


def test_per_episode_builders_defer_nothing(cubes):
    builder = SceneBuilder(ArenaConfig(), cubes, compile_per_episode=True)
    assert builder.deferred_textures == ()
    assert builder.deferred_meshes == ()


def test_bad_deferred_texture_indices_are_named(cubes):
    with pytest.raises(ValueError, match="index must be >= 0"):
        DeferredTexture(-1, cubes[0].visual.texture_file)
    builder = SceneBuilder(ArenaConfig(), cubes[:1], compile_per_episode=False)
    model = builder.model
    renderer = SceneRenderer(model, 32, 32)
    try:
        with pytest.raises(ValueError, match=f"index {model.ntex} out of range"):
            upload_deferred_textures(
                model, renderer._context, [DeferredTexture(model.ntex, Path("unused.png"))]
            )
    finally:
        renderer.close()
