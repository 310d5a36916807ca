"""Instruction templates in the style of Grasp-Anything(++), filled with a referring expression."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lgrasp_env.language.referring_expression import ReferringExpression

TEMPLATES: tuple[str, ...] = (
    "grasp the {ref}",
    "pick up the {ref}",
    "give me the {ref}",
    "grab the {ref}",
    "hand me the {ref}",
    "please pick up the {ref}",
    "can you grasp the {ref} for me?",
    "I need the {ref}, please pick it up",
    "locate the {ref} on the table and grasp it",
    "pick up the {ref} and lift it off the table",
)


@dataclass(frozen=True)
class Instruction:
    text: str
    template: str
    expression: ReferringExpression
    target_instance: str


def make_instruction(
    expression: ReferringExpression, target_instance: str, rng: np.random.Generator
) -> Instruction:
    template = TEMPLATES[int(rng.integers(len(TEMPLATES)))]
    return Instruction(template.format(ref=expression.text), template, expression, target_instance)
