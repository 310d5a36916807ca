"""ObjectMixture: several object sets in chosen proportions, for training data.

Written ``scanned:3+procedural:1+primitives:1`` (weights are relative; a bare name weighs 1).
Each training scene draws its objects from one set, picked by weight; test scenes always come
from the *test set* (the first named, unless given), so ``test_seen`` / ``test_unseen`` measure
the objects users grasp. A seen object whose mesh is also an unseen object's (two labels on one
bottle, say) is left out of training and ``test_seen``, so ``test_unseen`` never shows a shape
the model was trained on.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import lru_cache

from lgrasp_env.cli_errors import ConfigError
from lgrasp_env.exceptions import UnknownNameError
from lgrasp_env.objects.object_model import ObjectModel
from lgrasp_env.objects.object_set import ObjectSet, load_object_set, object_set_names


@dataclass(frozen=True)
class ObjectMixture:
    """Object sets with relative weights; ``parse`` reads the command-line form."""

    components: tuple[tuple[str, float], ...]
    test_set: str

    @classmethod
    def parse(cls, text: str, test_set: str | None = None) -> ObjectMixture:
        names = object_set_names()
        components: list[tuple[str, float]] = []
        for part in text.split("+"):
            name, _, weight_text = part.strip().partition(":")
            if name not in names:
                raise UnknownNameError("object set", name, names)
            try:
                weight = float(weight_text) if weight_text else 1.0
            except ValueError:
                raise ConfigError(
                    f"object_set: weight of {name!r} must be a number > 0, got {weight_text!r}"
                ) from None
            if not math.isfinite(weight) or weight <= 0:
                raise ConfigError(f"object_set: weight of {name!r} must be > 0, got {weight}")
            if name in dict(components):
                raise ConfigError(f"object_set: {name!r} is named twice in {text!r}")
            components.append((name, weight))
        test = components[0][0] if test_set is None else test_set
        if test not in names:
            raise UnknownNameError("test object set", test, names)
        return cls(tuple(components), test)

    @property
    def is_single(self) -> bool:
        return len(self.components) == 1 and self.components[0][0] == self.test_set

    def fractions(self) -> dict[str, float]:
        total = sum(w for _, w in self.components)
        return {name: w / total for name, w in self.components}

    def choose(self, u: float) -> str:
        """The set of a training scene, for a uniform draw ``u`` in [0, 1)."""
        cumulative = 0.0
        for name, fraction in self.fractions().items():
            cumulative += fraction
            if u < cumulative:
                return name
        return self.components[-1][0]


def mesh_fingerprint(obj: ObjectModel) -> str | None:
    """sha256 of the object's visual mesh file; None for objects drawn from primitives (a
    red and a blue cube of one size are different objects, not one mesh twice)."""
    if obj.visual.mesh_file is None:
        return None
    return hashlib.sha256(obj.visual.mesh_file.read_bytes()).hexdigest()


def mesh_twins(object_set: ObjectSet) -> tuple[str, ...]:
    """Seen objects that share their mesh with an unseen object of the same set."""
    unseen = {mesh_fingerprint(o) for o in object_set.select("unseen")} - {None}
    return tuple(o.id for o in object_set.select("seen") if mesh_fingerprint(o) in unseen)


@lru_cache(maxsize=8)
def training_object_set(name: str) -> ObjectSet:
    """Set ``name`` without its seen objects' mesh twins of unseen objects (see module doc)."""
    full = load_object_set(name)
    twins = set(mesh_twins(full))
    if not twins:
        return full
    return ObjectSet(
        name=full.name,
        objects=tuple(o for o in full.objects if o.id not in twins),
        seen_ids=frozenset(full.seen_ids - twins),
    )
