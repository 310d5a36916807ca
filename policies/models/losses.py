"""Map losses: GR-ConvNet's sum of smooth-L1 over the four maps, GG-CNN's sum of MSE."""

from __future__ import annotations

from typing import Literal

import torch
import torch.nn.functional as F

from lgrasp_env.exceptions import UnknownNameError
from policies.models import GraspMaps

LOSS_KINDS = ("smooth_l1", "mse")
MAP_KEYS = ("pos", "cos", "sin", "width")


def grasp_map_loss(
    pred: GraspMaps,
    target: dict[str, torch.Tensor],
    kind: Literal["smooth_l1", "mse"] = "smooth_l1",
) -> dict[str, torch.Tensor]:
    """``{"loss": total, "pos": ..., "cos": ..., "sin": ..., "width": ...}``.

    ``target`` holds (B, 1, H, W) maps under ``pos``, ``cos``, ``sin``, ``width``; each term
    is the mean over pixels, as in GR-ConvNet's ``compute_loss``.
    """
    if kind not in LOSS_KINDS:
        raise UnknownNameError("loss", kind, LOSS_KINDS)
    fn = F.smooth_l1_loss if kind == "smooth_l1" else F.mse_loss
    terms = {
        key: fn(getattr(pred, key), target[key].to(getattr(pred, key).dtype)) for key in MAP_KEYS
    }
    return {"loss": sum(terms.values()), **terms}  # type: ignore[dict-item]


def default_loss_kind(model_name: str) -> Literal["smooth_l1", "mse"]:
    """The loss each architecture was published with (MSE for GG-CNN)."""
    return "mse" if model_name == "ggcnn" else "smooth_l1"
