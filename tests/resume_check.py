"""Resume tests: interrupt a training run mid-epoch through its text encoder, then resume."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import torch


class CrashAfter:
    """Wraps an encoder and raises KeyboardInterrupt on its ``calls``-th ``encode``."""

    def __init__(self, encoder, calls: int):
        self.inner, self.left, self.dim = encoder, calls, encoder.dim

    def encode(self, texts):
        self.left -= 1
        if self.left == 0:
            raise KeyboardInterrupt
        return self.inner.encode(texts)


def crash_then_resume(
    make_cfg: Callable[..., Any], out: Path, encoder: Any, calls: int
) -> dict[str, Any]:
    """Train ``make_cfg(out, save_every=1)`` until the encoder's ``calls``-th call (epoch 2's
    second batch), check ``last.pt`` stopped at epoch 1 step 1, resume; the final ``last.pt``."""
    from policies.train import train

    with pytest.raises(KeyboardInterrupt):
        train(make_cfg(out, save_every=1), CrashAfter(encoder, calls))
    state = torch.load(out / "last.pt", weights_only=False)
    assert (state["epoch"], state["step"]) == (1, 1)
    train(make_cfg(out, save_every=1, resume=True), encoder)
    return torch.load(out / "last.pt", weights_only=False)
