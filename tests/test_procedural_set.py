"""The procedural object set: determinism, splits, names, language, errors, env use."""

from __future__ import annotations

import numpy as np
import pytest

from lgrasp_env.envs.episode_builder import choose_objects
from lgrasp_env.language.referring_expression import SceneObjectInfo, choose_expression, resolve
from lgrasp_env.objects.object_set import load_object_set
from lgrasp_env.objects.procedural.object_build import build_object, procedural_cache
from lgrasp_env.objects.procedural.object_naming import COLOR_WORDS
from lgrasp_env.objects.procedural.object_spec import draw_spec
from lgrasp_env.objects.procedural.shape_generator import CATEGORIES, shape_geometry
from lgrasp_env.objects.procedural.texture_generator import make_texture


def test_specs_are_a_pure_function_of_seed_and_index():
    assert draw_spec(3, 17) == draw_spec(3, 17)
    assert draw_spec(3, 17) != draw_spec(4, 17)
    a, b = shape_geometry(draw_spec(0, 5).shape), shape_geometry(draw_spec(0, 5).shape)
    np.testing.assert_array_equal(a[0].vertices, b[0].vertices)
    np.testing.assert_array_equal(
        make_texture(draw_spec(0, 5).appearance), make_texture(draw_spec(0, 5).appearance)
    )
    # Object k does not depend on the pool size.
    small, large = (
        load_object_set("procedural", pool_size=10),
        load_object_set("procedural", pool_size=30),
    )
    assert small.objects == large.objects[:10]


def test_builds_are_deterministic_and_validated(tmp_path):
    spec = draw_spec(0, 2)
    first, stats = build_object(spec, cache=procedural_cache(tmp_path / "a"))
    second, _ = build_object(spec, cache=procedural_cache(tmp_path / "b"))
    assert not stats["cached"] and stats["validated"] >= 1
    assert first.graspable
    assert first.resting_poses[0].grasps == second.resting_poses[0].grasps
    for a, b in zip(first.collision, second.collision, strict=True):
        assert a.mesh_file.read_bytes() == b.mesh_file.read_bytes()
    assert first.visual.mesh_file.read_bytes() == second.visual.mesh_file.read_bytes()
    assert first.visual.texture_file.read_bytes() == second.visual.texture_file.read_bytes()
    cached, stats = build_object(spec, cache=procedural_cache(tmp_path / "a"))
    assert stats["cached"] and cached.resting_poses == first.resting_poses


def test_splits_are_disjoint_and_cover_the_pool():
    objects = load_object_set("procedural", pool_size=500)
    seen = {o.id for o in objects.select("seen")}
    unseen = {o.id for o in objects.select("unseen")}
    assert seen and unseen and not seen & unseen
    assert seen | unseen == {o.id for o in objects.select("all")}
    assert len(unseen) == 100


def test_every_object_has_words_and_every_category_occurs():
    objects = load_object_set("procedural", pool_size=1000).objects
    assert {o.category for o in objects} == set(CATEGORIES)
    for obj in objects:
        assert obj.name and obj.synonyms and obj.colors
        assert all(c in COLOR_WORDS for c in obj.colors)
        assert obj.colors[0] in obj.name and obj.name.endswith(
            draw_spec(0, int(obj.id[-5:])).shape.noun
        )
        # The designed grasp fits the 2F-85 with its side gaps (85 mm - 2 x 6 mm).
        assert 0.004 <= obj.resting_poses[0].grasps[0].opening <= 0.073
        assert all(size > 0 for size in obj.extent) and 0.03 <= obj.mass <= 0.35
        assert 0.6 <= obj.friction[0] <= 1.2
    assert len({o.name for o in objects}) > 300  # names are diverse enough for clutter


def test_instructions_are_unique_in_500_cluttered_scenes():
    pool = load_object_set("procedural", pool_size=1000).objects
    rng = np.random.default_rng(0)
    named = 0
    for _ in range(500):
        objects = choose_objects(pool, int(rng.integers(4, 9)), rng)
        infos = [
            SceneObjectInfo(
                f"obj{i}",
                o.names,
                o.category,
                o.colors,
                (float(rng.uniform(0.3, 0.6)), float(rng.uniform(-0.2, 0.2)), 0.05),
            )
            for i, o in enumerate(objects)
        ]
        expression = choose_expression(infos[0], infos, rng)
        if expression is not None:
            assert resolve(expression, infos) == ["obj0"]
            named += 1
    assert named >= 490


@pytest.mark.parametrize(
    "bad", [{"pool_size": 0}, {"pool_size": -3}, {"pool_size": 2.5}, {"seed": -1}]
)
def test_bad_parameters_raise_a_clear_error(bad):
    field = next(iter(bad))
    with pytest.raises(ValueError, match=field):
        load_object_set("procedural", **bad)


def test_negative_or_unknown_shape_input_is_rejected():
    from lgrasp_env.objects.procedural.shape_generator import draw_shape

    with pytest.raises(ValueError, match="category"):
        draw_shape(np.random.default_rng(0), category="spaceship")


def test_env_runs_offline_and_compiles_only_the_episode(tmp_path, monkeypatch):
    import gymnasium as gym

    import lgrasp_env  # noqa: F401
    import policies

    monkeypatch.setenv("LGRASP_CACHE", str(tmp_path))
    env = gym.make("LangGrasp-Single-v0", object_set="procedural", object_split="seen")
    oracle = policies.load("oracle")
    outcomes = []
    for seed in (1, 2, 1):
        obs, _ = env.reset(seed=seed)
        model = env.unwrapped.builder.model
        assert model.nbody < 30  # robot + arena + one object, not the 800 seen objects
        oracle.reset(env.unwrapped)
        _, _, _, _, info = env.step(oracle.act(obs))
        outcomes.append((obs["instruction"], obs["rgb"].sum(), info["success"]))
    assert outcomes[0] == outcomes[2]  # same seed, same images and outcome
    assert any(o[2] for o in outcomes)
    env.close()


# Recorded on the commit before per-episode compilation existed (d308da9): the shared-model
# path the small sets use must give the same instructions, images and outcomes.
RECORDED_PRIMITIVES = [
    ("LangGrasp-Single-v0", 1, "please pick up the small purple cylinder", "519a70fb2314", True),
    ("LangGrasp-Cluttered-v0", 2, "please pick up the small blue capsule", "9abc66784c85", True),
]


@pytest.mark.parametrize("env_id,seed,instruction,rgb_hash,success", RECORDED_PRIMITIVES)
def test_small_sets_keep_their_recorded_episodes(env_id, seed, instruction, rgb_hash, success):
    import hashlib

    import gymnasium as gym

    import lgrasp_env  # noqa: F401
    import policies

    env = gym.make(env_id, object_set="primitives")
    assert not env.unwrapped.builder.compile_per_episode
    obs, _ = env.reset(seed=seed)
    oracle = policies.load("oracle")
    oracle.reset(env.unwrapped)
    _, _, _, _, info = env.step(oracle.act(obs))
    assert obs["instruction"] == instruction
    assert hashlib.sha256(obs["rgb"].tobytes()).hexdigest()[:12] == rgb_hash
    assert info["success"] is success
    env.close()


def test_reused_render_context_draws_what_a_fresh_one_draws(tmp_path, monkeypatch):
    """Per-episode models keep a fixed asset layout; re-uploading only the object slots into
    the old GL context must give the pixels a new context gives."""
    import gymnasium as gym

    import lgrasp_env  # noqa: F401
    from lgrasp_env.scene.arena import CAMERA_NAME
    from lgrasp_env.scene.scene_renderer import SceneRenderer

    monkeypatch.setenv("LGRASP_CACHE", str(tmp_path))
    objects = load_object_set("procedural", pool_size=40)
    env = gym.make("LangGrasp-Cluttered-v0", object_set=objects, num_objects=(3, 4)).unwrapped
    env.reset(seed=0)
    env.reset(seed=1)  # the renderer now holds the assets of seed 0's objects, re-uploaded
    reused = env._renderer().rgbd(env.data, CAMERA_NAME)[0]
    fresh_renderer = SceneRenderer(env.scene.model, *env.image_size)
    fresh = fresh_renderer.rgbd(env.data, CAMERA_NAME)[0]
    fresh_renderer.close()
    np.testing.assert_array_equal(reused, fresh)
    env.close()
