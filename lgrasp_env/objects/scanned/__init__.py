"""Scanned-object library: YCB-style textured meshes → MuJoCo-ready objects with grasp labels.

``make_scanned_set()`` builds (or loads from the cache) every object folder under the root;
``python -m lgrasp_env.objects.scanned.build_cli`` does the same from the shell, and
``python -m lgrasp_env.objects.scanned.fetch`` downloads official YCB objects.
"""

from __future__ import annotations

from lgrasp_env.objects.scanned.object_builder import BuildConfig, BuildReport, build_object
from lgrasp_env.objects.scanned.object_split import load_seen_ids
from lgrasp_env.objects.scanned.scanned_set import build_objects, make_scanned_set

__all__ = [
    "BuildConfig",
    "BuildReport",
    "build_object",
    "build_objects",
    "load_seen_ids",
    "make_scanned_set",
]
