"""Object sets: named collections of ObjectModels, and the registry the envs look them up in."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from lgrasp_env.exceptions import UnknownNameError
from lgrasp_env.objects.object_model import ObjectModel

ObjectSplit = Literal["seen", "unseen", "all"]
OBJECT_SPLITS: tuple[str, ...] = ("seen", "unseen", "all")


@dataclass(frozen=True)
class ObjectSet:
    """A named, ordered collection of objects with a seen/unseen split.

    ``seen_ids`` names the objects used for training; every other object counts as unseen,
    so objects a user adds to a set are unseen until the split names them.

    ``materialize``, when set, turns one of ``objects`` into its built form (assets on disk,
    validated grasps): sets too large to build up front (``procedural``) list cheap unbuilt
    descriptions and build an object when an episode first uses it. None: already built.
    """

    name: str
    objects: tuple[ObjectModel, ...]
    seen_ids: frozenset[str] = frozenset()
    materialize: Callable[[ObjectModel], ObjectModel] | None = None

    def select(self, split: str = "all") -> tuple[ObjectModel, ...]:
        if split not in OBJECT_SPLITS:
            raise UnknownNameError("object split", split, OBJECT_SPLITS)
        if split == "all":
            return self.objects
        want_seen = split == "seen"
        return tuple(o for o in self.objects if (o.id in self.seen_ids) == want_seen)

    def get(self, object_id: str) -> ObjectModel:
        for obj in self.objects:
            if obj.id == object_id:
                return obj
        raise UnknownNameError(
            f"object in set {self.name!r}", object_id, [o.id for o in self.objects]
        )


ObjectSetFactory = Callable[..., ObjectSet]
_FACTORIES: dict[str, ObjectSetFactory] = {}


def register_object_set(name: str, factory: ObjectSetFactory) -> None:
    """Register a factory ``(**kwargs) -> ObjectSet`` under ``name``."""
    _FACTORIES[name] = factory


def load_object_set(name: str, **kwargs) -> ObjectSet:
    """Build the object set registered as ``name`` (e.g. ``"primitives"``, ``"scanned"``)."""
    _register_builtin_sets()
    if name not in _FACTORIES:
        raise UnknownNameError("object set", name, _FACTORIES)
    return _FACTORIES[name](**kwargs)


def object_set_names() -> tuple[str, ...]:
    _register_builtin_sets()
    return tuple(sorted(_FACTORIES))


def object_set_factory(name: str) -> Callable[..., ObjectSet]:
    """The function ``load_object_set(name, **kwargs)`` calls (to check which kwargs it takes)."""
    _register_builtin_sets()
    if name not in _FACTORIES:
        raise UnknownNameError("object set", name, _FACTORIES)
    return _FACTORIES[name]


def _register_builtin_sets() -> None:
    # Deferred so that importing lgrasp_env does not pull in trimesh/coacd.
    if "primitives" not in _FACTORIES:
        from lgrasp_env.objects.primitive_set import make_primitive_set

        register_object_set("primitives", make_primitive_set)
    if "scanned" not in _FACTORIES:
        from lgrasp_env.objects.scanned import make_scanned_set

        register_object_set("scanned", make_scanned_set)
    if "procedural" not in _FACTORIES:
        from lgrasp_env.objects.procedural import make_procedural_set

        register_object_set("procedural", make_procedural_set)
