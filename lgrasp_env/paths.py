"""Where external, read-only data lives: the Menagerie root and the scanned-object root.

Resolution order for each: explicit argument > environment variable > ``../shared/<sub>``
beside the project checkout (the layout used in tests and CI). Nothing here is copied
into the project; it is read where it lies.
"""

from __future__ import annotations

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent
ASSETS_DIR = PROJECT_ROOT / "assets"
SHARED_FALLBACK = PROJECT_ROOT.parent / "shared"


def shared_root() -> Path | None:
    """``../shared`` beside the checkout, or ``$LGRASP_SHARED``; None when absent."""
    env = os.environ.get("LGRASP_SHARED")
    path = Path(env) if env else SHARED_FALLBACK
    return path if path.is_dir() else None


def ensure_menagerie_root() -> None:
    """Point the ``mujoco_menagerie`` package at ``../shared/menagerie`` when no root is set.

    Users online leave both unset and the package downloads the same files.
    """
    if os.environ.get("MENAGERIE_ROOT"):
        return
    shared = shared_root()
    if shared is not None and (shared / "menagerie").is_dir():
        os.environ["MENAGERIE_ROOT"] = str(shared / "menagerie")


def objects_root(explicit: str | os.PathLike[str] | None = None) -> Path | None:
    """Root folder of scanned objects: argument, ``$LGRASP_OBJECTS``, or ``../shared/objects``."""
    if explicit is not None:
        return Path(explicit)
    env = os.environ.get("LGRASP_OBJECTS")
    if env:
        return Path(env)
    shared = shared_root()
    if shared is not None and (shared / "objects").is_dir():
        return shared / "objects"
    return None


def cache_dir() -> Path:
    """Build cache for generated assets (``$LGRASP_CACHE`` or ``~/.cache/lgrasp_env``)."""
    env = os.environ.get("LGRASP_CACHE")
    path = Path(env) if env else Path.home() / ".cache" / "lgrasp_env"
    path.mkdir(parents=True, exist_ok=True)
    return path
