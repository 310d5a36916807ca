"""MambaVision backbone (Hatamizadeh & Kautz, CVPR 2025) returning four dense feature maps.

Layer layout, parameter names and initialisation follow NVlabs/MambaVision so that official
checkpoints load by name (``load_pretrained_backbone``): a conv stem to H/4, two stages of
residual conv blocks, then two stages of windowed blocks whose first half are
MambaVisionMixer and last half self-attention, with a strided conv between stages.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from lgrasp_env.exceptions import UnknownNameError
from policies.models.mambavision_mixer import MambaVisionMixer
from policies.models.mambavision_weights import load_pretrained_backbone, read_backbone_state_dict
from policies.models.selective_scan import ScanMode


@dataclass(frozen=True)
class MambaVisionConfig:
    """Backbone dimensions; stage i has ``dim * 2**i`` channels."""

    dim: int
    in_dim: int
    depths: tuple[int, int, int, int]
    num_heads: tuple[int, int, int, int]
    window_size: tuple[int, int, int, int] = (8, 8, 14, 7)
    mlp_ratio: float = 4.0
    drop_path_rate: float = 0.2
    d_state: int = 8
    d_conv: int = 3

    @property
    def channels(self) -> tuple[int, int, int, int]:
        return tuple(self.dim * 2**i for i in range(4))  # type: ignore[return-value]


BACKBONE_CONFIGS: dict[str, MambaVisionConfig] = {
    "T": MambaVisionConfig(dim=80, in_dim=32, depths=(1, 3, 8, 4), num_heads=(2, 4, 8, 16)),
    "T2": MambaVisionConfig(dim=80, in_dim=32, depths=(1, 3, 11, 4), num_heads=(2, 4, 8, 16)),
    "S": MambaVisionConfig(dim=96, in_dim=64, depths=(3, 3, 7, 5), num_heads=(2, 4, 8, 16)),
    # CPU-trainable: same block types and windowing, a fraction of the width and depth.
    "small": MambaVisionConfig(
        dim=32, in_dim=16, depths=(1, 1, 2, 2), num_heads=(2, 4, 8, 16), drop_path_rate=0.0
    ),
}


def backbone_config(name: str) -> MambaVisionConfig:
    if name not in BACKBONE_CONFIGS:
        raise UnknownNameError("MambaVision config", name, BACKBONE_CONFIGS)
    return BACKBONE_CONFIGS[name]


def attention_block_indices(depth: int) -> range:
    """The official "last half" rule: which blocks of a windowed stage are self-attention."""
    return range(depth // 2 + 1, depth) if depth % 2 else range(depth // 2, depth)


class DropPath(nn.Module):
    """Stochastic depth per sample (the identity at eval)."""

    def __init__(self, p: float = 0.0):
        super().__init__()
        self.p = p

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.p == 0.0 or not self.training:
            return x
        keep = x.new_empty((x.shape[0],) + (1,) * (x.ndim - 1)).bernoulli_(1 - self.p)
        return x * keep / (1 - self.p)


class PatchEmbed(nn.Module):
    """Two stride-2 conv-BN-ReLU layers: (B, in_chans, H, W) -> (B, dim, H/4, W/4)."""

    def __init__(self, in_chans: int, in_dim: int, dim: int):
        super().__init__()
        self.proj = nn.Identity()
        self.conv_down = nn.Sequential(
            nn.Conv2d(in_chans, in_dim, 3, 2, 1, bias=False),
            nn.BatchNorm2d(in_dim, eps=1e-4),
            nn.ReLU(),
            nn.Conv2d(in_dim, dim, 3, 2, 1, bias=False),
            nn.BatchNorm2d(dim, eps=1e-4),
            nn.ReLU(),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv_down(self.proj(x))


class ConvBlock(nn.Module):
    """x + BN(conv3x3(GELU(BN(conv3x3(x)))))."""

    def __init__(self, dim: int, drop_path: float = 0.0):
        super().__init__()
        self.conv1 = nn.Conv2d(dim, dim, 3, 1, 1)
        self.norm1 = nn.BatchNorm2d(dim, eps=1e-5)
        self.act1 = nn.GELU(approximate="tanh")
        self.conv2 = nn.Conv2d(dim, dim, 3, 1, 1)
        self.norm2 = nn.BatchNorm2d(dim, eps=1e-5)
        self.drop_path = DropPath(drop_path)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.norm2(self.conv2(self.act1(self.norm1(self.conv1(x)))))
        return x + self.drop_path(y)


class Attention(nn.Module):
    """Multi-head self-attention over a window's tokens (no relative position bias)."""

    def __init__(self, dim: int, num_heads: int):
        super().__init__()
        self.num_heads = num_heads
        self.qkv = nn.Linear(dim, dim * 3, bias=True)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, c = x.shape
        qkv = (
            self.qkv(x).reshape(b, n, 3, self.num_heads, c // self.num_heads).permute(2, 0, 3, 1, 4)
        )
        y = F.scaled_dot_product_attention(qkv[0], qkv[1], qkv[2])
        return self.proj(y.transpose(1, 2).reshape(b, n, c))


class Mlp(nn.Module):
    def __init__(self, dim: int, hidden: int):
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.act = nn.GELU()
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(self.act(self.fc1(x)))


class Block(nn.Module):
    """Pre-norm token block: x + mixer(LN(x)), then x + MLP(LN(x))."""

    def __init__(
        self, dim: int, num_heads: int, attention: bool, cfg: MambaVisionConfig, drop_path: float
    ):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        self.mixer: nn.Module = (
            Attention(dim, num_heads)
            if attention
            else MambaVisionMixer(dim, cfg.d_state, cfg.d_conv)
        )
        self.drop_path = DropPath(drop_path)
        self.norm2 = nn.LayerNorm(dim)
        self.mlp = Mlp(dim, int(dim * cfg.mlp_ratio))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.drop_path(self.mixer(self.norm1(x)))
        return x + self.drop_path(self.mlp(self.norm2(x)))


class Downsample(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.reduction = nn.Sequential(nn.Conv2d(dim, 2 * dim, 3, 2, 1, bias=False))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.reduction(x)


def window_partition(x: torch.Tensor, ws: int) -> torch.Tensor:
    """(B, C, H, W) with H, W multiples of ws -> (B * nW, ws*ws, C), row-major in each window."""
    b, c, h, w = x.shape
    x = x.view(b, c, h // ws, ws, w // ws, ws).permute(0, 2, 4, 3, 5, 1)
    return x.reshape(-1, ws * ws, c)


def window_reverse(windows: torch.Tensor, ws: int, h: int, w: int) -> torch.Tensor:
    """Inverse of ``window_partition``."""
    c = windows.shape[-1]
    x = windows.view(-1, h // ws, w // ws, ws, ws, c).permute(0, 5, 1, 3, 2, 4)
    return x.reshape(-1, c, h, w)


class MambaVisionLayer(nn.Module):
    """One stage; ``forward`` returns (pre-downsample feature, downsampled input of next stage)."""

    def __init__(
        self, index: int, cfg: MambaVisionConfig, drop_paths: list[float], fit_window: bool = False
    ):
        super().__init__()
        self.fit_window = fit_window
        dim = cfg.channels[index]
        depth = cfg.depths[index]
        self.conv = index < 2
        self.window_size = cfg.window_size[index]
        if self.conv:
            self.blocks = nn.ModuleList(ConvBlock(dim, drop_paths[j]) for j in range(depth))
        else:
            attn = set(attention_block_indices(depth))
            self.blocks = nn.ModuleList(
                Block(dim, cfg.num_heads[index], j in attn, cfg, drop_paths[j])
                for j in range(depth)
            )
        self.downsample = Downsample(dim) if index < 3 else None

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        if self.conv:
            for block in self.blocks:
                x = block(x)
        else:
            _, _, h, w = x.shape
            ws = self.window_size
            if self.fit_window:
                ws = min(ws, max(h, w))
            # Padded zeros are not masked, as in the official model.
            pad_b, pad_r = (ws - h % ws) % ws, (ws - w % ws) % ws
            padded = F.pad(x, (0, pad_r, 0, pad_b)) if pad_b or pad_r else x
            tokens = window_partition(padded, ws)
            for block in self.blocks:
                tokens = block(tokens)
            x = window_reverse(tokens, ws, h + pad_b, w + pad_r)[:, :, :h, :w].contiguous()
        return x, (self.downsample(x) if self.downsample is not None else None)


class LayerNorm2d(nn.LayerNorm):
    """LayerNorm over channels of a (B, C, H, W) map."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return super().forward(x.permute(0, 2, 3, 1)).permute(0, 3, 1, 2)


class MambaVision(nn.Module):
    """Backbone; ``forward`` returns the 4 stage maps at strides 4, 8, 16, 32.

    ``num_classes > 0`` adds the classifier's ``norm`` and ``head`` (for parameter parity with
    the official model); ``feature_norm`` adds the segmentation variant's ``outnorm{i}``.
    ``fit_windows`` shrinks a windowed stage's window to its map when the map is smaller. The
    windows (14, 7) are sized so that at 224² one window is the whole map; at 128² the 8×8 and
    4×4 maps would be zero-padded to 14×14 and 7×7, three times the tokens, and fitting keeps
    one window per map instead. It changes the outputs, so it is off for official weights.
    """

    def __init__(
        self,
        cfg: MambaVisionConfig,
        in_chans: int = 3,
        num_classes: int = 0,
        feature_norm: bool = True,
        scan_mode: ScanMode = "auto",
        fit_windows: bool = False,
    ):
        super().__init__()
        self.cfg = cfg
        self.patch_embed = PatchEmbed(in_chans, cfg.in_dim, cfg.dim)
        rates = torch.linspace(0, cfg.drop_path_rate, sum(cfg.depths)).tolist()
        starts = [sum(cfg.depths[:i]) for i in range(4)]
        self.levels = nn.ModuleList(
            MambaVisionLayer(i, cfg, rates[starts[i] : starts[i] + cfg.depths[i]], fit_windows)
            for i in range(4)
        )
        if feature_norm:
            for i, c in enumerate(cfg.channels):
                self.add_module(f"outnorm{i}", LayerNorm2d(c))
        self.feature_norm = feature_norm
        if num_classes > 0:
            self.norm = nn.BatchNorm2d(cfg.channels[-1])
            self.head = nn.Linear(cfg.channels[-1], num_classes)
        self.apply(_init_weights)
        self.set_scan_mode(scan_mode)

    def set_scan_mode(self, mode: ScanMode) -> None:
        """Force the scan implementation of every mixer (``auto`` picks per call)."""
        for module in self.modules():
            if isinstance(module, MambaVisionMixer):
                module.scan_mode = mode

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        x = self.patch_embed(x)
        features = []
        for i, level in enumerate(self.levels):
            feature, x = level(x)
            features.append(getattr(self, f"outnorm{i}")(feature) if self.feature_norm else feature)
        return features

    def load_pretrained_backbone(self, path: str | Path) -> list[str]:
        """Load official weights by name; returns the model keys the file did not provide."""
        return load_pretrained_backbone(self, path)


__all__ = [
    "BACKBONE_CONFIGS",
    "MambaVision",
    "MambaVisionConfig",
    "MambaVisionMixer",
    "backbone_config",
    "load_pretrained_backbone",
    "read_backbone_state_dict",
]


def _init_weights(m: nn.Module) -> None:
    # The official _init_weights runs after construction and resets every Linear, dt_proj
    # included, so a fresh model starts with a zero dt bias.
    if isinstance(m, nn.Linear):
        nn.init.trunc_normal_(m.weight, std=0.02)
        if m.bias is not None:
            nn.init.zeros_(m.bias)
    elif isinstance(m, nn.LayerNorm):
        nn.init.ones_(m.weight)
        nn.init.zeros_(m.bias)
