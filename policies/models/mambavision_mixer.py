"""MambaVisionMixer: the token mixer of MambaVision's first-half windowed blocks.

Unlike Mamba's mixer it runs a non-causal depthwise conv on both halves, scans only one of
them (no SiLU(z) gating) and concatenates the two before the output projection.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from policies.models.selective_scan import ScanMode, selective_scan


class MambaVisionMixer(nn.Module):
    """Mamba mixer with a non-causal conv and an ungated SSM half concatenated to a conv half."""

    def __init__(
        self, d_model: int, d_state: int = 8, d_conv: int = 3, scan_mode: ScanMode = "auto"
    ):
        super().__init__()
        self.d_inner = d_model  # expand = 1
        self.half = self.d_inner // 2
        self.dt_rank = math.ceil(d_model / 16)
        self.d_state = d_state
        self.scan_mode: ScanMode = scan_mode
        self.in_proj = nn.Linear(d_model, self.d_inner, bias=False)
        self.x_proj = nn.Linear(self.half, self.dt_rank + 2 * d_state, bias=False)
        self.dt_proj = nn.Linear(self.dt_rank, self.half, bias=True)
        a = torch.arange(1, d_state + 1, dtype=torch.float32).repeat(self.half, 1)
        self.A_log = nn.Parameter(torch.log(a))
        self.D = nn.Parameter(torch.ones(self.half))
        self.out_proj = nn.Linear(self.d_inner, d_model, bias=False)
        self.conv1d_x = nn.Conv1d(self.half, self.half, d_conv, groups=self.half, bias=False)
        self.conv1d_z = nn.Conv1d(self.half, self.half, d_conv, groups=self.half, bias=False)

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        _, length, _ = tokens.shape
        x, z = self.in_proj(tokens).transpose(1, 2).chunk(2, dim=1)  # (B', h, L) each
        x = F.silu(F.conv1d(x, self.conv1d_x.weight, padding="same", groups=self.half))
        z = F.silu(F.conv1d(z, self.conv1d_z.weight, padding="same", groups=self.half))
        x_dbl = self.x_proj(x.transpose(1, 2))  # (B', L, R + 2N)
        dt, b, c = torch.split(x_dbl, [self.dt_rank, self.d_state, self.d_state], dim=-1)
        # dt_proj adds its bias and the scan adds it again: the official double bias (MambaVision
        # issue #32), kept so pretrained checkpoints behave as trained.
        delta = self.dt_proj(dt).transpose(1, 2)
        y = selective_scan(
            x,
            delta,
            -torch.exp(self.A_log.float()),
            b.transpose(1, 2),
            c.transpose(1, 2),
            self.D.float(),
            delta_bias=self.dt_proj.bias.float(),
            delta_softplus=True,
            mode=self.scan_mode,
        )
        assert y.shape[-1] == length
        return self.out_proj(torch.cat([y, z], dim=1).transpose(1, 2))
