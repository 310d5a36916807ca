"""The seen/unseen object split, kept as data in ``assets/object_split.json``."""

from __future__ import annotations

import json
from pathlib import Path

from lgrasp_env.exceptions import AssetError
from lgrasp_env.paths import ASSETS_DIR

DEFAULT_SPLIT_FILE = ASSETS_DIR / "object_split.json"


def load_seen_ids(split_file: str | Path | None = None) -> frozenset[str]:
    """Ids the split marks as seen; every other object (named unseen or not named) is unseen."""
    path = Path(split_file) if split_file is not None else DEFAULT_SPLIT_FILE
    try:
        raw = json.loads(path.read_text())
    except FileNotFoundError as error:
        raise AssetError(f"{path}: object split file not found") from error
    except json.JSONDecodeError as error:
        raise AssetError(f"{path}: object split is not valid JSON ({error})") from error
    seen = raw.get("seen") if isinstance(raw, dict) else None
    if not isinstance(seen, list) or not all(isinstance(s, str) for s in seen):
        raise AssetError(f"{path}: expected {{'seen': [object ids], 'unseen': [...]}}")
    overlap = set(seen) & set(raw.get("unseen", []))
    if overlap:
        raise AssetError(f"{path}: ids listed as both seen and unseen: {sorted(overlap)}")
    return frozenset(seen)
