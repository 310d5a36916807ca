"""lgrasp-env: language-driven grasping benchmark environments in MuJoCo.

``import lgrasp_env`` registers ``LangGrasp-Single-v0``, ``LangGrasp-Cluttered-v0`` and their
``-v1`` versions (packed layout; see ``lgrasp_env.registration``) with
Gymnasium and stays light: MuJoCo, trimesh, coacd and torch load only when used.
"""

from __future__ import annotations

import os as _os

# Headless by default: without a display, MuJoCo must render through EGL. Set before any
# `import mujoco`; an explicit MUJOCO_GL (egl, osmesa, glfw) always wins.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"

from lgrasp_env.exceptions import (
    AssetError,
    InvalidActionError,
    LGraspError,
    SceneError,
    UnknownNameError,
)
from lgrasp_env.grasp import Grasp, GraspPose
from lgrasp_env.metrics import rectangle_iou, rectangle_match
from lgrasp_env.registration import ENV_IDS, register_envs

register_envs()

__version__ = "0.1.0"

__all__ = [
    "ENV_IDS",
    "AssetError",
    "Grasp",
    "GraspPose",
    "InvalidActionError",
    "LGraspError",
    "SceneError",
    "UnknownNameError",
    "rectangle_iou",
    "rectangle_match",
    "__version__",
]
