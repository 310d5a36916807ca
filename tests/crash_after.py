"""A text encoder that raises on its n-th call: interrupts training mid-epoch in resume tests."""

from __future__ import annotations


class CrashAfter:
    """Wraps an encoder and raises KeyboardInterrupt on its ``calls``-th ``encode``."""

    def __init__(self, encoder, calls: int):
        self.inner, self.left, self.dim = encoder, calls, encoder.dim

    def encode(self, texts):
        self.left -= 1
        if self.left == 0:
            raise KeyboardInterrupt
        return self.inner.encode(texts)
