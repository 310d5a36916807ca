"""Procedural household objects: thousands of generated, textured, grasp-validated objects.

``make_procedural_set()`` draws the pool (cheap); objects are built at first use and cached
(``python -m lgrasp_env.objects.procedural.build_cli`` builds many ahead, in parallel).
"""

from __future__ import annotations

from lgrasp_env.objects.procedural.procedural_set import build_objects, make_procedural_set

__all__ = ["build_objects", "make_procedural_set"]
