"""GR-ConvNet (Kumra et al. 2020) with text added at the bottleneck, as in LGD's lgrconvnet3.

The sentence embedding goes through ``y_flatten`` (MLP to H/4 values) and is broadcast so
that it varies along image rows only, then added to the residual trunk's output. LGD adds it
to ``x.clone().detach()``, which cuts every gradient to the visual encoder; ``faithful=True``
reproduces that, the default trains the whole network.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import nn

from policies.models import GraspMaps


@dataclass(frozen=True)
class GRConvNetConfig:
    in_channels: int = 3
    """3 for RGB, 4 for RGB-D."""
    text_dim: int = 384
    """Size of the sentence embedding."""
    channel_size: int = 32
    """Width of the first conv (GR-ConvNet default 32)."""
    image_size: int = 224
    """Training resolution; fixes the text MLP's output length (image_size / 4 rows)."""
    dropout: float = 0.1
    """Dropout before each output head."""
    faithful: bool = False
    """Reproduce LGD's detach of the visual features (no gradient to the encoder)."""


class ResidualBlock(nn.Module):
    """x + BN(conv3x3(ReLU(BN(conv3x3(x))))), no activation after the sum."""

    def __init__(self, channels: int):
        super().__init__()
        self.conv1 = nn.Conv2d(channels, channels, 3, padding=1)
        self.bn1 = nn.BatchNorm2d(channels)
        self.conv2 = nn.Conv2d(channels, channels, 3, padding=1)
        self.bn2 = nn.BatchNorm2d(channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.bn2(self.conv2(F.relu(self.bn1(self.conv1(x)))))


class GRConvNetText(nn.Module):
    """``forward(image (B, C, H, W), text (B, text_dim)) -> GraspMaps`` at (H, W).

    ``forward(image (V, C, H, W), text (B, text_dim), image_index (B,))``: sample b reads view
    ``image_index[b]``; the encoder up to the text bottleneck runs once per view.
    """

    shares_views = True  # forward takes image_index (scene batches)

    def __init__(self, config: GRConvNetConfig | None = None):
        super().__init__()
        config = config or GRConvNetConfig()
        self.config = config
        c = config.channel_size
        self.conv1 = nn.Conv2d(config.in_channels, c, 9, 1, 4)
        self.bn1 = nn.BatchNorm2d(c)
        self.conv2 = nn.Conv2d(c, 2 * c, 4, 2, 1)
        self.bn2 = nn.BatchNorm2d(2 * c)
        self.conv3 = nn.Conv2d(2 * c, 4 * c, 4, 2, 1)
        self.bn3 = nn.BatchNorm2d(4 * c)
        self.res1, self.res2, self.res3, self.res4, self.res5 = (
            ResidualBlock(4 * c) for _ in range(5)
        )
        self.y_flatten = nn.Sequential(
            nn.Linear(config.text_dim, 256),
            nn.GELU(),
            nn.Linear(256, 128),
            nn.GELU(),
            nn.Linear(128, config.image_size // 4),
            nn.GELU(),
        )
        self.conv4 = nn.ConvTranspose2d(4 * c, 2 * c, 4, 2, 1, output_padding=1)
        self.bn4 = nn.BatchNorm2d(2 * c)
        self.conv5 = nn.ConvTranspose2d(2 * c, c, 4, 2, 2, output_padding=1)
        self.bn5 = nn.BatchNorm2d(c)
        self.conv6 = nn.ConvTranspose2d(c, c, 9, 1, 4)
        self.pos_output = nn.Conv2d(c, 1, 2)
        self.cos_output = nn.Conv2d(c, 1, 2)
        self.sin_output = nn.Conv2d(c, 1, 2)
        self.width_output = nn.Conv2d(c, 1, 2)
        self.dropout = nn.Dropout(config.dropout)
        for m in self.modules():
            if isinstance(m, nn.Conv2d | nn.ConvTranspose2d):
                nn.init.xavier_uniform_(m.weight, gain=1)

    def config_dict(self) -> dict:
        return asdict(self.config)

    def forward(
        self, image: torch.Tensor, text: torch.Tensor, image_index: torch.Tensor | None = None
    ) -> GraspMaps:
        x = F.relu(self.bn1(self.conv1(image)))
        x = F.relu(self.bn2(self.conv2(x)))
        x = F.relu(self.bn3(self.conv3(x)))
        x = self.res5(self.res4(self.res3(self.res2(self.res1(x)))))
        if image_index is not None:
            x = x[image_index]
        e = self.y_flatten(text)  # (B, rows)
        if e.shape[1] != x.shape[2]:  # evaluated at another resolution than trained
            e = F.interpolate(e[:, None], size=x.shape[2], mode="linear", align_corners=False)[:, 0]
        e = e[:, None, :, None].expand(-1, x.shape[1], -1, x.shape[3])
        x = (x.clone().detach() if self.config.faithful else x) + e
        x = F.relu(self.bn4(self.conv4(x)))
        x = F.relu(self.bn5(self.conv5(x)))
        x = self.dropout(self.conv6(x))
        maps = [
            h(x) for h in (self.pos_output, self.cos_output, self.sin_output, self.width_output)
        ]
        if maps[0].shape[-2:] != image.shape[-2:]:
            maps = [F.interpolate(m, size=image.shape[-2:], mode="bilinear") for m in maps]
        return GraspMaps(*maps)
