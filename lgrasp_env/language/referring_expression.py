"""Referring expressions: the shortest description that singles out the target in a scene.

An expression is structured data (``ReferringExpression``) first and text second, so the
same ``matches`` predicate that generates it can check that it resolves to one object.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

ExpressionType = Literal["name", "category", "attribute", "relation"]
# Image-left is world +y (the camera looks down with the robot at the bottom of the image).
RELATIONS = ("leftmost", "rightmost", "nearest", "farthest")
_RELATION_PHRASES = {
    "leftmost": "{noun} on the left",
    "rightmost": "{noun} on the right",
    "nearest": "{noun} closest to the robot",
    "farthest": "{noun} farthest from the robot",
}


def mentions_image_direction(instruction: str) -> bool:
    """Whether ``instruction`` uses a spatial relation, which rotating or flipping the image
    would change (augmentations must leave such samples alone)."""
    text = instruction.lower()
    return any(p.format(noun="").strip() in text for p in _RELATION_PHRASES.values())


# Objects whose coordinates differ by less than this are not told apart by a relation.
RELATION_MARGIN = 0.04


@dataclass(frozen=True)
class SceneObjectInfo:
    """What the language module knows about one object instance in a scene."""

    instance: str
    names: tuple[str, ...]  # name first, then synonyms
    category: str
    colors: tuple[str, ...]
    position: tuple[float, float, float]


@dataclass(frozen=True)
class ReferringExpression:
    type: ExpressionType
    noun: str  # a name, a synonym or the category
    color: str | None = None
    relation: str | None = None

    @property
    def text(self) -> str:
        noun = f"{self.color} {self.noun}" if self.color else self.noun
        if self.relation is not None:
            return _RELATION_PHRASES[self.relation].format(noun=noun)
        return noun


def _noun_matches(expression: ReferringExpression, obj: SceneObjectInfo) -> bool:
    noun_ok = expression.noun == obj.category or expression.noun in obj.names
    return noun_ok and (expression.color is None or expression.color in obj.colors)


def _relation_key(relation: str, obj: SceneObjectInfo) -> float:
    x, y, _ = obj.position
    return {"leftmost": y, "rightmost": -y, "nearest": -x, "farthest": x}[relation]


def resolve(expression: ReferringExpression, scene: Sequence[SceneObjectInfo]) -> list[str]:
    """Instances the expression refers to (exactly one for a valid instruction)."""
    candidates = [o for o in scene if _noun_matches(expression, o)]
    if expression.relation is None or not candidates:
        return [o.instance for o in candidates]
    ranked = sorted(candidates, key=lambda o: _relation_key(expression.relation, o), reverse=True)
    if len(ranked) > 1:
        gap = _relation_key(expression.relation, ranked[0]) - _relation_key(
            expression.relation, ranked[1]
        )
        if gap < RELATION_MARGIN:
            return [o.instance for o in ranked[:2]]  # ambiguous: too close to call
    return [ranked[0].instance]


def unique_expressions(
    target: SceneObjectInfo, scene: Sequence[SceneObjectInfo]
) -> list[ReferringExpression]:
    """Every candidate expression for ``target`` that resolves to it alone, simplest first."""
    candidates: list[ReferringExpression] = []
    for name in target.names:
        candidates.append(ReferringExpression("name", name))
    candidates.append(ReferringExpression("category", target.category))
    for color in target.colors:
        candidates.append(ReferringExpression("attribute", target.category, color=color))
        if color not in target.names[0].split():
            candidates.append(ReferringExpression("attribute", target.names[0], color=color))
    unique = [e for e in candidates if resolve(e, scene) == [target.instance]]
    if unique:
        return _deduplicate(unique)
    for noun_expression in candidates:
        for relation in RELATIONS:
            expression = ReferringExpression(
                "relation", noun_expression.noun, noun_expression.color, relation
            )
            if resolve(expression, scene) == [target.instance]:
                unique.append(expression)
    return _deduplicate(unique)


def _deduplicate(expressions: list[ReferringExpression]) -> list[ReferringExpression]:
    seen: set[str] = set()
    result = []
    for e in expressions:
        if e.text not in seen:
            seen.add(e.text)
            result.append(e)
    return result


def choose_expression(
    target: SceneObjectInfo, scene: Sequence[SceneObjectInfo], rng: np.random.Generator
) -> ReferringExpression | None:
    """A random unique expression, favouring the object's own name; None if impossible."""
    options = unique_expressions(target, scene)
    if not options:
        return None
    weights = np.array(
        [3.0 if e.type == "name" and e.noun == target.names[0] else 1.0 for e in options]
    )
    return options[int(rng.choice(len(options), p=weights / weights.sum()))]
