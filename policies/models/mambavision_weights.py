"""Reading official MambaVision checkpoints (``.pth.tar`` or HF ``model.safetensors``)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import torch

from lgrasp_env.exceptions import AssetError

if TYPE_CHECKING:
    from policies.models.mambavision import MambaVision


def read_backbone_state_dict(path: str | Path) -> dict[str, torch.Tensor]:
    """Official checkpoint keys with wrappers stripped (``.pth.tar`` or HF ``model.safetensors``)."""
    path = Path(path)
    if not path.is_file():
        raise AssetError(
            f"MambaVision weights file not found: {path} (expected a .pth.tar from "
            "NVlabs/MambaVision or a Hugging Face model.safetensors)"
        )
    if path.suffix == ".safetensors":
        from safetensors.torch import load_file

        raw = load_file(str(path))
        prefix = "model."
    else:
        raw = torch.load(path, map_location="cpu", weights_only=False)
        if isinstance(raw, dict) and "state_dict" in raw:
            raw = raw["state_dict"]
        elif isinstance(raw, dict) and "model" in raw:
            raw = raw["model"]
        prefix = None
    state: dict[str, torch.Tensor] = {}
    for key, value in raw.items():
        for wrapper in ("module.", "encoder.") if prefix is None else (prefix,):
            if key.startswith(wrapper):
                key = key[len(wrapper) :]
        state[key] = value
    return state


def load_pretrained_backbone(model: MambaVision, path: str | Path) -> list[str]:
    """Load ``path`` into ``model`` (strict=False), skipping ``norm.*``/``head.*`` and keys
    whose shape differs (e.g. a 4-channel stem). Returns the model keys left at their init."""
    state = read_backbone_state_dict(path)
    own = model.state_dict()
    usable = {
        k: v
        for k, v in state.items()
        if not k.startswith(("norm.", "head.")) and k in own and own[k].shape == v.shape
    }
    if not usable:
        raise AssetError(f"{path} holds no MambaVision backbone keys (saw e.g. {list(state)[:3]})")
    model.load_state_dict(usable, strict=False)
    return sorted(k for k in own if k not in usable)
