"""GG-CNN (Morrison et al. 2018) with text, as LGD's lggcnn: 224 in, 224 out.

Six conv/transposed-conv layers with ReLU; the last transposed conv uses padding 5 so that a
224 input comes back at 224. The embedding goes through ``y_flatten`` to one value per
bottleneck row and is added after conv3; LGD adds it to detached features (``faithful``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import nn

from policies.models import GraspMaps


@dataclass(frozen=True)
class GGCNNConfig:
    in_channels: int = 3
    """3 for RGB, 4 for RGB-D."""
    text_dim: int = 384
    """Size of the sentence embedding."""
    image_size: int = 224
    """Training resolution; fixes the text MLP's output length (bottleneck rows)."""
    faithful: bool = False
    """Reproduce LGD's detach of the visual features (no gradient to the encoder)."""


def bottleneck_rows(image_size: int) -> int:
    size = image_size
    for kernel, stride, pad in ((9, 3, 3), (5, 2, 2), (3, 2, 1)):
        size = (size + 2 * pad - kernel) // stride + 1
    return size


class GGCNNText(nn.Module):
    """``forward(image (B, C, H, W), text (B, text_dim)) -> GraspMaps`` at (H, W).

    ``forward(image (V, C, H, W), text (B, text_dim), image_index (B,))``: sample b reads view
    ``image_index[b]``; the three encoder convs run once per view.
    """

    shares_views = True  # forward takes image_index (scene batches)

    def __init__(self, config: GGCNNConfig | None = None):
        super().__init__()
        config = config or GGCNNConfig()
        self.config = config
        self.conv1 = nn.Conv2d(config.in_channels, 32, 9, 3, 3)
        self.conv2 = nn.Conv2d(32, 16, 5, 2, 2)
        self.conv3 = nn.Conv2d(16, 8, 3, 2, 1)
        self.convt1 = nn.ConvTranspose2d(8, 8, 3, 2, 1, output_padding=1)
        self.convt2 = nn.ConvTranspose2d(8, 16, 5, 2, 2, output_padding=1)
        self.convt3 = nn.ConvTranspose2d(16, 32, 9, 3, 5, output_padding=1)
        self.y_flatten = nn.Sequential(
            nn.Linear(config.text_dim, 256),
            nn.GELU(),
            nn.Linear(256, 128),
            nn.GELU(),
            nn.Linear(128, 64),
            nn.GELU(),
            nn.Linear(64, bottleneck_rows(config.image_size)),
            nn.GELU(),
        )
        self.pos_output = nn.Conv2d(32, 1, 2)
        self.cos_output = nn.Conv2d(32, 1, 2)
        self.sin_output = nn.Conv2d(32, 1, 2)
        self.width_output = nn.Conv2d(32, 1, 2)
        for m in self.modules():
            if isinstance(m, nn.Conv2d | nn.ConvTranspose2d):
                nn.init.xavier_uniform_(m.weight, gain=1)

    def config_dict(self) -> dict:
        return asdict(self.config)

    def forward(
        self, image: torch.Tensor, text: torch.Tensor, image_index: torch.Tensor | None = None
    ) -> GraspMaps:
        x = F.relu(self.conv1(image))
        x = F.relu(self.conv2(x))
        x = F.relu(self.conv3(x))
        if image_index is not None:
            x = x[image_index]
        e = self.y_flatten(text)
        if e.shape[1] != x.shape[2]:
            e = F.interpolate(e[:, None], size=x.shape[2], mode="linear", align_corners=False)[:, 0]
        x = (x.detach() if self.config.faithful else x) + e[:, None, :, None]
        x = F.relu(self.convt1(x))
        x = F.relu(self.convt2(x))
        x = F.relu(self.convt3(x))
        maps = [
            h(x) for h in (self.pos_output, self.cos_output, self.sin_output, self.width_output)
        ]
        if maps[0].shape[-2:] != image.shape[-2:]:
            maps = [F.interpolate(m, size=image.shape[-2:], mode="bilinear") for m in maps]
        return GraspMaps(*maps)
