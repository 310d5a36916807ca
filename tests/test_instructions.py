"""Every instruction names exactly one object of its scene."""

from __future__ import annotations

import numpy as np
import pytest

from lgrasp_env.language.instruction_templates import TEMPLATES
from lgrasp_env.language.referring_expression import (
    RELATIONS,
    ReferringExpression,
    SceneObjectInfo,
    choose_expression,
    mentions_image_direction,
    resolve,
)
from lgrasp_env.objects.object_set import load_object_set


def _random_scene(rng, pool, n):
    chosen = [pool[i] for i in rng.choice(len(pool), size=n, replace=False)]
    return [
        SceneObjectInfo(
            f"obj{i}",
            o.names,
            o.category,
            o.colors,
            (rng.uniform(0.36, 0.64), rng.uniform(-0.19, 0.19), 0.02),
        )
        for i, o in enumerate(chosen)
    ]


def test_generated_expressions_resolve_uniquely_in_random_scenes():
    pool = load_object_set("primitives").objects
    rng = np.random.default_rng(0)
    types = set()
    for _ in range(500):
        scene = _random_scene(rng, pool, int(rng.integers(1, 9)))
        for target in scene:
            expression = choose_expression(target, scene, rng)
            if expression is None:
                continue
            assert resolve(expression, scene) == [target.instance], expression.text
            types.add(expression.type)
    assert {"name", "category", "attribute"} <= types


def test_duplicate_names_fall_back_to_a_spatial_relation():
    # Two objects with the same name and look (like the two salad-dressing bottles).
    a = SceneObjectInfo("obj0", ("salad dressing bottle",), "bottle", ("green",), (0.5, 0.15, 0.0))
    b = SceneObjectInfo("obj1", ("salad dressing bottle",), "bottle", ("green",), (0.5, -0.15, 0.0))
    rng = np.random.default_rng(1)
    expression = choose_expression(a, [a, b], rng)
    assert expression is not None and expression.type == "relation"
    assert resolve(expression, [a, b]) == ["obj0"]
    assert "left" in expression.text or "robot" in expression.text


def test_relation_phrases_are_detected_for_augmentation():
    for relation in RELATIONS:
        text = ReferringExpression("relation", "cup", "red", relation).text
        assert mentions_image_direction(f"please grasp the {text}"), text
    for plain in ("grasp the red cup", "pick up the large blue block", "hand me the bottle"):
        assert not mentions_image_direction(plain)


def test_relation_too_close_to_call_is_ambiguous():
    a = SceneObjectInfo("obj0", ("cup",), "cup", ("red",), (0.5, 0.01, 0.0))
    b = SceneObjectInfo("obj1", ("cup",), "cup", ("red",), (0.5, -0.01, 0.0))
    assert len(resolve(ReferringExpression("relation", "cup", relation="leftmost"), [a, b])) == 2
    assert choose_expression(a, [a, b], np.random.default_rng(0)) is None


@pytest.mark.parametrize("seed", range(6))
def test_env_instruction_resolves_to_target(cluttered_env, seed):
    obs, info = cluttered_env.reset(seed=seed)
    env = cluttered_env.unwrapped
    from lgrasp_env.envs.episode_builder import scene_object_infos

    scene = scene_object_infos(env.data, env.scene)
    assert resolve(env.instruction.expression, scene) == [info["target_instance"]]
    assert info["instruction_meta"]["expression"] in obs["instruction"]
    assert info["instruction_meta"]["template"] in TEMPLATES


def test_describe_scene_gives_unique_instructions(cluttered_env):
    cluttered_env.reset(seed=9)
    env = cluttered_env.unwrapped
    records = env.describe_scene()
    assert records
    segmentation = env.segmentation()
    body_of = {inst.instance: inst.body_id for inst in env.scene.instances}
    for record in records:
        assert record["instruction"] and record["rectangles"]
        # Every ground-truth rectangle is centred on its own object in the image.
        for rectangle in record["rectangles"]:
            u, v = int(rectangle.x), int(rectangle.y)
            assert segmentation[v, u] == body_of[record["instance"]], record["instance"]
    # Describing a scene does not change what the env does next.
    obs_a, _ = cluttered_env.reset(seed=10)
    cluttered_env.reset(seed=9)
    env.describe_scene()
    env.describe_scene()
    assert cluttered_env.reset(seed=10)[0]["instruction"] == obs_a["instruction"]
