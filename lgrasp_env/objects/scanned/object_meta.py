"""ObjectMeta: the optional ``meta.json`` of a scanned-object folder, with defaults."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

from lgrasp_env.exceptions import AssetError

META_FILE = "meta.json"


@dataclass(frozen=True)
class ObjectMeta:
    """Names and physical overrides of one object; every field has a default."""

    id: str
    name: str
    category: str = "object"
    colors: tuple[str, ...] = ()
    synonyms: tuple[str, ...] = ()
    source: str = ""
    mass: float | None = None  # kg; None: volume × density
    density: float | None = None  # kg/m^3; None: the build default
    friction: tuple[float, float, float] | None = None


def default_name(object_id: str) -> str:
    """``ycb_006_mustard_bottle`` → ``mustard bottle``: drop the dataset prefix and index."""
    name = re.sub(r"^(ycb|hope|libero)_", "", object_id)
    name = re.sub(r"^\d+_", "", name)
    return name.replace("_", " ").strip() or object_id


def read_object_meta(folder: Path) -> ObjectMeta:
    """Read ``folder/meta.json`` if present; the folder name is the object id."""
    object_id = folder.name
    path = folder / META_FILE
    if not path.is_file():
        return ObjectMeta(id=object_id, name=default_name(object_id))
    try:
        raw = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise AssetError(f"{path}: not valid JSON ({error})") from error
    if not isinstance(raw, dict):
        raise AssetError(f"{path}: expected a JSON object, got {type(raw).__name__}")

    def positive(key: str) -> float | None:
        value = raw.get(key)
        if value is None:
            return None
        if not isinstance(value, int | float) or value <= 0:
            raise AssetError(f"{path}: {key!r} must be a positive number, got {value!r}")
        return float(value)

    friction = raw.get("friction")
    if friction is not None:
        if isinstance(friction, int | float):
            friction = (float(friction), 0.005, 0.0001)
        elif not (isinstance(friction, list) and len(friction) == 3):
            raise AssetError(f"{path}: 'friction' must be a number or 3 numbers, got {friction!r}")
        friction = tuple(float(f) for f in friction)
    return ObjectMeta(
        id=object_id,
        name=str(raw.get("name") or default_name(object_id)),
        category=str(raw.get("category") or "object"),
        colors=tuple(str(c) for c in raw.get("colors", ())),
        synonyms=tuple(str(s) for s in raw.get("synonyms", ())),
        source=str(raw.get("source", "")),
        mass=positive("mass"),
        density=positive("density"),
        friction=friction,
    )
