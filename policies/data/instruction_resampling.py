"""Fresh instructions for training samples: the env's referring-expression generator, redrawn.

A stored sample carries the one instruction the env drew when its scene was made, and the env
favours the object's own name. A model that learns only names has nothing to go on for an
object it was never trained on. Redrawn instructions use the same generator: every
expression that singles out the target in its scene (name, synonym, category, colour + noun),
in one of the env's templates. The category and colour words also describe unseen objects.

The scene's objects come from the stored scene sentence ("A table with X, Y and Z."), read
against the names of the scene's object set (the manifest records it). A scene that does not
parse to exactly one list, or a target that shares its name with another object, keeps its
stored instruction. Spatial expressions need positions, which the layout does not store: a
sample stored with one keeps it, and redrawn ones are never spatial.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path

import numpy as np

from lgrasp_env.datasets import parse_stem, read_manifest, read_scene_description
from lgrasp_env.language.instruction_templates import TEMPLATES, make_instruction
from lgrasp_env.exceptions import UnknownNameError
from lgrasp_env.language.referring_expression import (
    ReferringExpression,
    SceneObjectInfo,
    mentions_image_direction,
    unique_expressions,
)

SCENE_PREFIX = "A table with "
# What an instruction names its target by (``InstructionResampler.kind``).
EXPRESSION_KINDS = ("name", "category", "colour + category", "colour + name", "relation", "unknown")
# (names, category, colours) of one object, by its primary name.
ObjectWords = tuple[tuple[str, ...], str, tuple[str, ...]]


def parse_scene_text(text: str, names: Sequence[str]) -> list[str] | None:
    """The object names a ``scene_text`` sentence lists, or None unless exactly one reading
    exists (names may themselves hold "and", e.g. "macaroni and cheese box")."""
    if not text.startswith(SCENE_PREFIX) or not text.endswith("."):
        return None
    body = text[len(SCENE_PREFIX) : -1]
    if body.startswith("a ") and body[2:] in names:
        return [body[2:]]
    readings: list[list[str]] = []

    def read(rest: str, parsed: list[str], separators: list[str]) -> None:
        for name in names:
            if not rest.startswith(name):
                continue
            tail = rest[len(name) :]
            if not tail:
                n = len(parsed) + 1
                if n >= 2 and separators == [", "] * (n - 2) + [" and "]:
                    readings.append([*parsed, name])
                continue
            for separator in (", ", " and "):
                if tail.startswith(separator):
                    read(tail[len(separator) :], [*parsed, name], [*separators, separator])

    read(body, [], [])
    distinct = {tuple(r) for r in readings}
    return list(distinct.pop()) if len(distinct) == 1 else None


@cache
def object_set_words(object_set: str) -> dict[str, ObjectWords]:
    """Primary name -> (names, category, colours) for every object of a registered set."""
    from lgrasp_env.objects.object_set import load_object_set  # heavy: only when a set is read

    return {
        o.name: (tuple(o.names), o.category, tuple(o.colors))
        for o in load_object_set(object_set).select("all")
    }


class InstructionResampler:
    """Draws a sample's instruction anew with probability ``probability`` (else keeps it).

    ``words`` maps an object-set name to its objects' words (default: the registered set's).
    """

    def __init__(
        self,
        root: str | os.PathLike[str],
        probability: float,
        words: Callable[[str], dict[str, ObjectWords]] = object_set_words,
    ) -> None:
        if not 0.0 <= probability <= 1.0:
            raise ValueError(f"probability must be in [0, 1], got {probability}")
        self.root, self.probability, self.words = Path(root), float(probability), words
        # A manifest from before sets were recorded has none: its samples keep their text.
        self.scene_sets = {r["id"]: r.get("object_set") for r in read_manifest(self.root)}
        self._options: dict[str, tuple[ReferringExpression, ...]] = {}
        self._categories: dict[str, str] = {}  # stem -> its target's category, once read

    def options(self, stem: str) -> tuple[ReferringExpression, ...]:
        """The non-spatial expressions that name ``stem``'s target alone (empty: keep)."""
        if stem not in self._options:
            self._options[stem] = self._find_options(stem)
        return self._options[stem]

    def _find_options(self, stem: str) -> tuple[ReferringExpression, ...]:
        scene_id, index = parse_stem(stem)
        object_set = self.scene_sets.get(scene_id)
        if object_set is None:
            return ()
        try:
            words = self.words(object_set)
        except UnknownNameError:  # a set this install does not register: keep the stored text
            return ()
        text, described = read_scene_description(self.root, scene_id)
        listed = parse_scene_text(text, sorted(words, key=len, reverse=True))
        if listed is None or index >= len(described) or listed.count(described[index]) != 1:
            return ()
        scene = [
            SceneObjectInfo(str(i), *words[name], position=(0.0, 0.0, 0.0))
            for i, name in enumerate(listed)
        ]
        target = scene[listed.index(described[index])]
        self._categories[stem] = target.category
        return tuple(e for e in unique_expressions(target, scene) if e.type != "relation")

    def instruction(self, stem: str, stored: str, rng: np.random.Generator) -> str:
        """``stored``, or with probability ``probability`` a fresh one: a kind of expression
        drawn uniformly among the target's (name, category, colour + category, colour +
        name), then one of that kind and a template. The env draws names three times as often
        as any other expression; here a category or colour word comes up in most redraws.
        One draw of ``rng`` decides whether to redraw, so the stream does not depend on the
        options."""
        redraw = rng.random() < self.probability
        options = self.options(stem)
        if not redraw or not options:
            return stored
        by_kind: dict[str, list[ReferringExpression]] = {}
        for e in options:
            by_kind.setdefault(self._expression_kind(stem, e), []).append(e)
        kinds = sorted(by_kind)
        of_kind = by_kind[kinds[int(rng.integers(len(kinds)))]]
        expression = of_kind[int(rng.integers(len(of_kind)))]
        return make_instruction(expression, "target", rng).text

    def all_instructions(self, stem: str) -> list[str]:
        """Every instruction ``instruction`` can return for ``stem`` besides the stored one."""
        return [t.format(ref=e.text) for e in self.options(stem) for t in TEMPLATES]

    def kind(self, stem: str, instruction: str) -> str:
        """What ``instruction`` names ``stem``'s target by: one of ``EXPRESSION_KINDS``
        ("unknown" where the scene does not read back or no option makes the text)."""
        if mentions_image_direction(instruction):
            return "relation"
        for e in self.options(stem):
            if any(instruction == t.format(ref=e.text) for t in TEMPLATES):
                return self._expression_kind(stem, e)
        return "unknown"

    def _expression_kind(self, stem: str, expression: ReferringExpression) -> str:
        if expression.type != "attribute":
            return expression.type
        category = self._categories.get(stem)
        return "colour + category" if expression.noun == category else "colour + name"
