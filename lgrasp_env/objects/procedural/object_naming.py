"""What a person calls a generated object: colour words, pattern words, size, noun, synonyms.

Colours are drawn from named families (the name is the word an instruction uses); the
pattern and size words make names like "the striped blue bottle" or "the small red mug".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Colour word → an RGB centre; draws jitter around it but stay recognisably that word.
COLOR_WORDS: dict[str, tuple[float, float, float]] = {
    "red": (0.80, 0.12, 0.10),
    "orange": (0.95, 0.50, 0.08),
    "yellow": (0.93, 0.82, 0.12),
    "green": (0.15, 0.60, 0.22),
    "blue": (0.12, 0.30, 0.80),
    "purple": (0.50, 0.20, 0.65),
    "pink": (0.95, 0.50, 0.70),
    "white": (0.92, 0.92, 0.90),
    "black": (0.10, 0.10, 0.11),
    "brown": (0.50, 0.30, 0.15),
    "grey": (0.55, 0.56, 0.58),
}
FRUIT_COLORS: dict[str, tuple[str, ...]] = {
    "apple": ("red", "green", "yellow"),
    "orange": ("orange",),
    "lemon": ("yellow",),
    "plum": ("purple",),
    "lime": ("green",),
    "peach": ("orange", "pink"),
}
PATTERN_WORDS = {
    "solid": "",
    "two_tone": "two-tone",
    "striped": "striped",
    "dotted": "dotted",
    "labelled": "labelled",
}
NOUN_SYNONYMS: dict[str, tuple[str, ...]] = {
    "bottle": ("flask",),
    "jar": ("pot",),
    "can": ("tin",),
    "cup": ("tumbler",),
    "box": ("package",),
    "carton": ("pack",),
    "mug": ("coffee mug",),
    "bowl": ("dish",),
    "hammer": ("tool",),
    "mallet": ("tool",),
    "brush": ("tool",),
    "apple": ("fruit",),
    "orange": ("fruit",),
    "lemon": ("fruit",),
    "plum": ("fruit",),
    "lime": ("fruit",),
    "peach": ("fruit",),
}


@dataclass(frozen=True)
class ObjectWords:
    name: str
    synonyms: tuple[str, ...]
    colors: tuple[str, ...]


def jittered_color(word: str, rng: np.random.Generator) -> tuple[float, float, float]:
    """An RGB near ``word``'s centre (brightness and channel jitter that keep the word)."""
    rgb = np.asarray(COLOR_WORDS[word]) * rng.uniform(0.85, 1.1) + rng.normal(0.0, 0.03, 3)
    return tuple(float(c) for c in np.clip(rgb, 0.02, 0.98))  # type: ignore[return-value]


def draw_color_words(noun: str, patterned: bool, rng: np.random.Generator) -> tuple[str, ...]:
    """One colour word, or two different ones when the pattern has an accent colour."""
    if noun in FRUIT_COLORS:  # fruit keeps its natural colours and no print
        choices = FRUIT_COLORS[noun]
        return (choices[int(rng.integers(len(choices)))],)
    words = list(COLOR_WORDS)
    first = words[int(rng.integers(len(words)))]
    if not patterned:
        return (first,)
    rest = [w for w in words if w != first]
    return (first, rest[int(rng.integers(len(rest)))])


def size_word(quantile: float) -> str:
    return "small" if quantile < 0.3 else "large" if quantile > 0.7 else ""


def object_words(noun: str, colors: tuple[str, ...], pattern: str, quantile: float) -> ObjectWords:
    """ "striped blue bottle" (+ "striped blue flask"); the first colour word is the main one."""
    adjectives = [size_word(quantile), PATTERN_WORDS[pattern], colors[0]]
    prefix = " ".join(a for a in adjectives if a)
    name = f"{prefix} {noun}"
    synonyms = [f"{prefix} {s}" for s in NOUN_SYNONYMS.get(noun, ())]
    if len(colors) > 1:
        synonyms.append(f"{colors[0]} and {colors[1]} {noun}")
    return ObjectWords(name, tuple(synonyms), colors)
