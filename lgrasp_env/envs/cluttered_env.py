"""``LangGrasp-Cluttered-v0`` and ``LangGrasp-Cluttered-v1``."""

from __future__ import annotations

from typing import Any

from lgrasp_env.envs.lang_grasp_env import LangGraspEnv


class ClutteredEnv(LangGraspEnv):
    """Grasp the object the instruction names among 4–8 objects, some touching.

    ## Description
    As ``LangGrasp-Single-v0``, with 4–8 distinct objects settled at rest in the workspace
    without interpenetration; about half are placed against a neighbour, and when the
    object split allows at least two share a category or a colour. The target is a graspable
    object with at least one ground-truth grasp whose fingers have room to come down (when
    one exists).

    ## Observation Space
    Same as ``LangGrasp-Single-v0``.

    ## Action Space
    Same as ``LangGrasp-Single-v0``.

    ## Rewards
    1.0 on success, else 0.0.

    ## Success
    Same as ``LangGrasp-Single-v0``; lifting any other object instead of, or together with,
    the target is ``wrong_object``.

    ## Randomizations
    Number of objects (uniform in ``num_objects``, default (4, 8)), which objects, their
    resting poses, yaws and positions, which object is the target, and the instruction. The
    instruction names the target uniquely: by name, category, colour + noun, or — when
    those collide — by a spatial relation ("on the left", "closest to the robot").
    Appearance randomisation as in ``LangGrasp-Single-v0``.

    ## Arguments
    Those of ``LangGrasp-Single-v0`` plus ``num_objects`` (min, max).

    ## Version History
    * v1: ``layout="packed"`` by default (convex footprints; at rest when every point of every
      object moves slower than 2 mm/s). Flat boxes that rock at ~0.03 rad/s, which v0 never
      accepts, now appear; more of the drawn objects fit (scanned scenes hold 5.5 objects on
      average, v0's 4.0); other scenes for the same seed; cheaper resets on scanned objects
      (fewer rejected layouts). Everything else as v0.
    * v0: initial release (``layout="sparse"``).
    """

    def __init__(self, **kwargs: Any):
        kwargs.pop("scene_kind", None)
        super().__init__(scene_kind="cluttered", **kwargs)
