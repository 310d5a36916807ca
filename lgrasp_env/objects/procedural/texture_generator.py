"""Product-like textures: solid, two-tone, striped, dotted, or a label band with text-like print.

A texture is an RGB image addressed by the lathe UVs: ``u`` runs around the object and
``v`` up its side, whose printed band is ``SIDE_V``; the rest is plain base colour (caps,
inner walls, handles). Pure numpy, a pure function of the ``AppearanceParams``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lgrasp_env.objects.procedural.lathe_geometry import SIDE_V

PATTERNS = ("solid", "two_tone", "striped", "dotted", "labelled")
TEXTURE_SIZE = 128


@dataclass(frozen=True)
class AppearanceParams:
    """Colours (RGB 0..1) and the pattern drawn on the side; ``seed`` fixes its details."""

    pattern: str
    base_rgb: tuple[float, float, float]
    accent_rgb: tuple[float, float, float]
    seed: int

    def __post_init__(self) -> None:
        if self.pattern not in PATTERNS:
            raise ValueError(f"pattern must be one of {PATTERNS}, got {self.pattern!r}")


def make_texture(appearance: AppearanceParams, size: int = TEXTURE_SIZE) -> np.ndarray:
    """(size, size, 3) uint8 image; row 0 is v = 1 (the top of the side)."""
    rng = np.random.default_rng(appearance.seed)
    base = np.asarray(appearance.base_rgb, dtype=np.float64)
    accent = np.asarray(appearance.accent_rgb, dtype=np.float64)
    image = np.empty((size, size, 3))
    image[:] = base
    v = 1.0 - (np.arange(size) + 0.5) / size  # per row
    u = (np.arange(size) + 0.5) / size  # per column
    side = (v >= SIDE_V[0]) & (v <= SIDE_V[1])
    t = (v - SIDE_V[0]) / (SIDE_V[1] - SIDE_V[0])  # 0..1 up the side
    pattern = appearance.pattern
    if pattern == "two_tone":
        split = rng.uniform(0.35, 0.65)
        image[side & (t > split)] = accent
    elif pattern == "striped":
        count = int(rng.integers(3, 7))
        duty = rng.uniform(0.35, 0.6)
        image[side & ((t * count) % 1.0 < duty)] = accent
    elif pattern == "dotted":
        rows, cols = int(rng.integers(3, 6)), int(rng.integers(6, 12))
        dt, du = (t * rows) % 1.0 - 0.5, (u * cols) % 1.0 - 0.5
        radius = rng.uniform(0.2, 0.35)
        dots = (dt[:, None] ** 2 + (du[None, :] * rows / cols * 2) ** 2) < radius**2
        image[side[:, None] & dots] = accent
    elif pattern == "labelled":
        low, high = rng.uniform(0.15, 0.3), rng.uniform(0.65, 0.85)
        band = side & (t > low) & (t < high)
        image[band] = accent
        ink = np.where(accent.mean() > 0.5, 0.08, 0.95) * np.ones(3)
        _print_text(image, band, u, rng, ink)
    elif pattern != "solid":
        raise ValueError(f"unknown pattern {pattern!r}")
    # A little shading noise so flat colours read as printed material, not CG primitives.
    image *= 1.0 + rng.normal(0.0, 0.02, (size, size, 1))
    return (np.clip(image, 0.0, 1.0) * 255).astype(np.uint8)


def _print_text(image: np.ndarray, band: np.ndarray, u: np.ndarray, rng, ink: np.ndarray) -> None:
    """Rows of word-like dark blocks on the label: one large 'brand' row, smaller lines."""
    rows = np.flatnonzero(band)
    if len(rows) < 8:
        return
    size = image.shape[1]
    top, height = rows[0], len(rows)
    lines = [(0.2, 0.25)] + [(0.55 + 0.15 * i, 0.07) for i in range(3)]
    start = rng.uniform(0.05, 0.2)
    for offset, thickness in lines:
        r0 = top + int(offset * height)
        r1 = min(top + height - 1, r0 + max(1, int(thickness * height)))
        col = int(start * size)
        while col < size * 0.45:  # one face's worth of text (u spans the whole way round)
            width = int(rng.integers(3, 10 if thickness > 0.2 else 6))
            image[r0:r1, col : col + width] = ink
            col += width + int(rng.integers(2, 4))


def write_png(image: np.ndarray, path) -> None:
    from PIL import Image

    Image.fromarray(image).save(path, optimize=False)
