"""lgrasp-env: language-driven grasping benchmark environments in MuJoCo.

``import lgrasp_env`` registers ``LangGrasp-Single-v0`` and ``LangGrasp-Cluttered-v0`` with
Gymnasium and stays light: MuJoCo, trimesh, coacd and torch load only when used.
"""

from __future__ import annotations

from lgrasp_env.exceptions import (
    AssetError,
    InvalidActionError,
    LGraspError,
    SceneError,
    UnknownNameError,
)
from lgrasp_env.grasp import Grasp, GraspPose

__version__ = "0.1.0"

__all__ = [
    "AssetError",
    "Grasp",
    "GraspPose",
    "InvalidActionError",
    "LGraspError",
    "SceneError",
    "UnknownNameError",
    "__version__",
]
