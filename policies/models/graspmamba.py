"""GraspMamba (Nguyen et al. 2024, arXiv 2409.14403): MambaVision features fused with text.

Per stage l, Φ_l = Conv3×3(Concat(Conv1×1(X_l), Conv1×1(T_exp))); top-down, F_L = Φ_L and
F_l = Φ_l + BilinearUpsample(Conv3×3(F_{l+1})). F_1 (H/4) goes through a GR-ConvNet-style
transposed-conv head to quality, cos 2θ, sin 2θ and width maps at input resolution.
``fusion="last"`` is the paper's ablation: text enters the last stage only.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Literal

import torch
import torch.nn.functional as F
from torch import nn

from lgrasp_env.exceptions import UnknownNameError
from policies.models import GraspMaps
from policies.models.mambavision import MambaVision, backbone_config
from policies.models.selective_scan import ScanMode

FUSION_MODES = ("hierarchical", "last")
HEAD_TYPES = ("grconvnet", "bilinear", "bilinear-half", "bilinear-quarter")
# The side, as a fraction of the input's, at which each bilinear head runs its two convs.
_HEAD_CONV_SCALES = {"bilinear": (2, 1), "bilinear-half": (4, 2), "bilinear-quarter": (4, 4)}


@dataclass(frozen=True)
class GraspMambaConfig:
    backbone: str = "small"
    """MambaVision config name: T, T2, S or small."""
    in_channels: int = 3
    """3 for RGB, 4 for RGB-D."""
    text_dim: int = 384
    """Size of the sentence embedding (384 MiniLM, 512 CLIP ViT-B/32)."""
    fusion_dim: int = 128
    """Channels F of every fused map."""
    fusion: Literal["hierarchical", "last"] = "hierarchical"
    """hierarchical: text at every stage; last: text at the last stage only (ablation)."""
    head: Literal["grconvnet", "bilinear", "bilinear-half", "bilinear-quarter"] = "grconvnet"
    """grconvnet: transposed-conv decoder; bilinear: ToolRGS's upsample + 3x3 convs, which
    halves a CPU training step at 224 (the 9x9 transposed conv at full size dominates);
    bilinear-half: the same layers run at H/4 and H/2 and the four maps upsampled to H (no
    full-resolution conv, the costliest part of a bilinear-head training step);
    bilinear-quarter: both convs and the 1x1 heads at H/4 (on scene batches the head is the
    largest per-sample cost)."""
    dropout: float = 0.1
    """Dropout before each output head."""
    scan_mode: ScanMode = "auto"
    """Selective-scan implementation (auto: chunked without grad, parallel with grad)."""
    fit_windows: bool = False
    """Shrink a windowed stage's window to its map when the map is smaller (MambaVision's
    ``fit_windows``); False pads, as the official model does."""


class StageFusion(nn.Module):
    """Φ = Conv3×3(Concat(Conv1×1(X), Conv1×1(T_exp))), followed by BN + GELU.

    ``image_index`` (B,): X holds distinct views and sample b reads view ``image_index[b]``;
    the convolutions of X, which the text does not enter, run once per view.
    """

    def __init__(self, channels: int, text_dim: int, fusion_dim: int, with_text: bool):
        super().__init__()
        self.visual = nn.Conv2d(channels, fusion_dim, 1)
        # A 1×1 conv on the tiled text vector equals a Linear broadcast over H×W, and is cheaper.
        self.text = nn.Linear(text_dim, fusion_dim) if with_text else None
        fused_in = 2 * fusion_dim if with_text else fusion_dim
        self.fuse = nn.Sequential(
            nn.Conv2d(fused_in, fusion_dim, 3, padding=1, bias=False),
            nn.BatchNorm2d(fusion_dim),
            nn.GELU(),
        )

    def forward(
        self, x: torch.Tensor, text: torch.Tensor, image_index: torch.Tensor | None = None
    ) -> torch.Tensor:
        if self.text is None:
            fused = self.fuse(self.visual(x))
            return fused if image_index is None else fused[image_index]
        # The 3×3 conv is linear in its input, so it splits over the concatenated halves; the
        # text half is spatially constant and needs no H×W map (conv_of_constant_map).
        conv, fusion_dim = self.fuse[0], self.visual.out_channels
        visual_weight, text_weight = conv.weight.split(fusion_dim, dim=1)
        constant = self.text(text)
        if x.shape[1] < fusion_dim:
            # Fewer input than fused channels (stage 1): fold the 1×1 conv into the 3×3, whose
            # bias, constant too, goes the text's way.
            folded = torch.einsum("ofkl,fc->ockl", visual_weight, self.visual.weight[:, :, 0, 0])
            fused = F.conv2d(x, folded, padding=conv.padding)
            bias = self.visual.bias.expand(text.shape[0], -1)
            constant, text_weight = torch.cat([bias, constant], 1), conv.weight
        else:
            fused = F.conv2d(self.visual(x), visual_weight, padding=conv.padding)
        if image_index is not None:
            fused = fused[image_index]
        fused = fused + conv_of_constant_map(text_weight, constant, fused.shape[-2:])
        return self.fuse[2](self.fuse[1](fused))


def conv_of_constant_map(
    weight: torch.Tensor, vector: torch.Tensor, size: tuple[int, int]
) -> torch.Tensor:
    """``conv2d(vector tiled over size, weight, padding=k // 2)``, (B, O, H, W), without the tile.

    Each output pixel sums the taps that land inside the zero-padded map: a tap's response
    (weight · vector) times whether its row and its column are inside, separably.
    """
    taps = torch.einsum("oikl,bi->bokl", weight, vector)
    kernel = weight.shape[-1]

    def inside(n: int) -> torch.Tensor:  # (kernel, n): tap j at p reads p + j - kernel // 2
        pos = (
            torch.arange(n, device=weight.device)
            + torch.arange(kernel, device=weight.device)[:, None]
        )
        pos = pos - kernel // 2
        return ((pos >= 0) & (pos < n)).to(weight.dtype)

    return torch.einsum("bokl,ky,lx->boyx", taps, inside(size[0]), inside(size[1]))


class GraspHead(nn.Module):
    """GR-ConvNet decoder: H/4 -> 3 transposed convs -> 4 k=2 heads at H (F=128 at 56 -> 224)."""

    def __init__(self, in_channels: int, dropout: float = 0.1):
        super().__init__()
        self.up = nn.Sequential(
            nn.ConvTranspose2d(in_channels, 64, 4, 2, 1, output_padding=1),
            nn.BatchNorm2d(64),
            nn.ReLU(),
            nn.ConvTranspose2d(64, 32, 4, 2, 2, output_padding=1),
            nn.BatchNorm2d(32),
            nn.ReLU(),
            nn.ConvTranspose2d(32, 32, 9, 1, 4),
        )
        self.dropout = nn.Dropout(dropout)
        self.pos_output = nn.Conv2d(32, 1, 2)
        self.cos_output = nn.Conv2d(32, 1, 2)
        self.sin_output = nn.Conv2d(32, 1, 2)
        self.width_output = nn.Conv2d(32, 1, 2)

    def forward(self, x: torch.Tensor, size: tuple[int, int]) -> GraspMaps:
        x = self.up(x)
        maps = [
            head(self.dropout(x))
            for head in (self.pos_output, self.cos_output, self.sin_output, self.width_output)
        ]
        if maps[0].shape[-2:] != size:  # inputs that are not multiples of 32
            maps = [F.interpolate(m, size=size, mode="bilinear", align_corners=False) for m in maps]
        return GraspMaps(*maps)


class BilinearGraspHead(nn.Module):
    """ToolRGS's head: bilinear x2, Conv3x3-BN-GELU, bilinear to H, Conv3x3-BN-GELU, 1x1 heads.

    ``conv_scales`` (s1, s2): the first conv runs at H/s1, the second and the 1x1 heads at
    H/s2, and the four maps are bilinear-resized to H. (2, 1) is ToolRGS's; (4, 2) and (4, 4)
    have the same parameters at ~1/4 and ~1/10 of the FLOPs.
    """

    def __init__(
        self, in_channels: int, dropout: float = 0.1, conv_scales: tuple[int, int] = (2, 1)
    ):
        super().__init__()
        self.conv_scales = conv_scales
        self.conv1 = nn.Sequential(
            nn.Conv2d(in_channels, 32, 3, padding=1, bias=False), nn.BatchNorm2d(32), nn.GELU()
        )
        self.conv2 = nn.Sequential(
            nn.Conv2d(32, 32, 3, padding=1, bias=False), nn.BatchNorm2d(32), nn.GELU()
        )
        self.dropout = nn.Dropout(dropout)
        self.outputs = nn.Conv2d(32, 4, 1)  # pos, cos, sin, width

    def forward(self, x: torch.Tensor, size: tuple[int, int]) -> GraspMaps:
        first, second = ((size[0] // s, size[1] // s) for s in self.conv_scales)
        x = self.conv2(_resize_to(self.conv1(_resize_to(x, first)), second))
        return GraspMaps(*_resize_to(self.outputs(self.dropout(x)), size).split(1, dim=1))


def _resize_to(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Bilinear resize, or ``x`` itself when it already has that size."""
    if tuple(x.shape[-2:]) == size:
        return x
    return F.interpolate(x, size=size, mode="bilinear", align_corners=False)


class GraspMamba(nn.Module):
    """``forward(image (B, C, H, W), text (B, text_dim)) -> GraspMaps``; H, W multiples of 32.

    ``forward(image (V, C, H, W), text (B, text_dim), image_index (B,))``: sample b reads view
    ``image_index[b]``; the backbone and the fusions' image convolutions, which do not read
    the text, run once per view.
    """

    shares_views = True  # forward takes image_index (scene batches)

    def __init__(self, config: GraspMambaConfig | None = None):
        super().__init__()
        config = config or GraspMambaConfig()
        if config.fusion not in FUSION_MODES:
            raise UnknownNameError("GraspMamba fusion", config.fusion, FUSION_MODES)
        if config.head not in HEAD_TYPES:
            raise UnknownNameError("GraspMamba head", config.head, HEAD_TYPES)
        self.config = config
        bb = backbone_config(config.backbone)
        self.backbone = MambaVision(
            bb,
            in_chans=config.in_channels,
            scan_mode=config.scan_mode,
            fit_windows=config.fit_windows,
        )
        last = len(bb.channels) - 1
        self.fusions = nn.ModuleList(
            StageFusion(
                c, config.text_dim, config.fusion_dim, config.fusion == "hierarchical" or i == last
            )
            for i, c in enumerate(bb.channels)
        )
        self.top_down = nn.ModuleList(
            nn.Conv2d(config.fusion_dim, config.fusion_dim, 3, padding=1) for _ in bb.channels[1:]
        )
        if config.head == "grconvnet":
            self.head: nn.Module = GraspHead(config.fusion_dim, config.dropout)
        else:
            scales = _HEAD_CONV_SCALES[config.head]
            self.head = BilinearGraspHead(config.fusion_dim, config.dropout, conv_scales=scales)

    def config_dict(self) -> dict:
        return asdict(self.config)

    def forward(
        self, image: torch.Tensor, text: torch.Tensor, image_index: torch.Tensor | None = None
    ) -> GraspMaps:
        features = self.backbone(image)
        phi = [
            fusion(x, text, image_index) for fusion, x in zip(self.fusions, features, strict=True)
        ]
        fused = phi[-1]
        for level in range(len(phi) - 2, -1, -1):
            up = self.top_down[level](fused)
            fused = phi[level] + F.interpolate(
                up, size=phi[level].shape[-2:], mode="bilinear", align_corners=False
            )
        return self.head(fused, tuple(image.shape[-2:]))
