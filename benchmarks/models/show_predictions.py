"""Each model's top grasp on the same test scenes, side by side:

    python -m benchmarks.models.show_predictions --data DIR [--out docs/household_predictions.png]

One row per scene (half from ``test_seen``, half from ``test_unseen``, drawn with ``--seed``),
one column per policy: the image, the ground-truth rectangles of the named object in thin
grey, the policy's top-1 rectangle (jaws thick), a tick or cross for the rectangle metric, and
the instruction above the row. Policies load by name as the benchmark loads them.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tyro

from lgrasp_env.datasets import depth_path, image_path, read_sample, read_split
from lgrasp_env.metrics import rectangle_match, rectangle_to_polygon

GT_COLOUR = (170, 170, 170)
JAW_COLOUR = (255, 40, 40)
OPENING_COLOUR = (40, 200, 255)


@dataclass(frozen=True)
class ShowPredictionsConfig:
    data: Path
    """Dataset root with test_seen / test_unseen splits."""
    out: Path = Path("docs/household_predictions.png")
    policies: tuple[str, ...] = ("graspmamba", "graspmamba-nofusion", "grconvnet", "ggcnn")
    scenes: int = 8
    """Rows: half seen, half unseen objects."""
    tile: int = 224
    seed: int = 0


def _pick(data: Path, count: int, seed: int) -> list[tuple[str, str]]:
    rng = np.random.default_rng(seed)
    picks: list[tuple[str, str]] = []
    for split, n in (("test_seen", count - count // 2), ("test_unseen", count // 2)):
        stems = read_split(data, split)
        if len(stems) < n:
            raise ValueError(f"split {split!r} of {data} has {len(stems)} samples, {n} needed")
        picks += [(split, stems[i]) for i in sorted(rng.choice(len(stems), n, replace=False))]
    return picks


def _draw_rect(draw, rect, scale: float, thick: bool) -> None:
    corners = np.asarray(rectangle_to_polygon(np.asarray(rect)[None])).reshape(4, 2) * scale
    p = [tuple(c) for c in corners]
    if not thick:
        draw.polygon(p, outline=GT_COLOUR)
        return
    draw.line([p[0], p[1]], fill=OPENING_COLOUR, width=2)
    draw.line([p[3], p[2]], fill=OPENING_COLOUR, width=2)
    draw.line([p[1], p[2]], fill=JAW_COLOUR, width=4)
    draw.line([p[3], p[0]], fill=JAW_COLOUR, width=4)


def show_predictions(cfg: ShowPredictionsConfig) -> Path:
    from PIL import Image, ImageDraw, ImageFont

    import policies

    loaded = [(name, policies.load(name)) for name in cfg.policies]
    rows = _pick(cfg.data, cfg.scenes, cfg.seed)
    font = ImageFont.load_default(size=13)
    header, caption = 22, 34
    width = len(loaded) * (cfg.tile + 4)
    sheet = Image.new("RGB", (width, header + len(rows) * (cfg.tile + caption)), "white")
    draw = ImageDraw.Draw(sheet)
    for j, (name, _) in enumerate(loaded):
        draw.text((j * (cfg.tile + 4) + 4, 4), name, fill="black", font=font)
    for i, (split, stem) in enumerate(rows):
        sample = read_sample(cfg.data, stem)
        rgb = np.asarray(Image.open(image_path(cfg.data, sample.scene_id)).convert("RGB"))
        depth_file = depth_path(cfg.data, sample.scene_id)
        obs = {"rgb": rgb, "instruction": sample.instruction}
        if depth_file.exists():
            obs["depth"] = np.load(depth_file)
        top = header + i * (cfg.tile + caption)
        text = f"[{split.replace('test_', '')}] {sample.instruction}"
        draw.text((4, top + 2), textwrap.shorten(text, 110), fill="black", font=font)
        scale = cfg.tile / rgb.shape[1]
        for j, (_, policy) in enumerate(loaded):
            tile = Image.fromarray(rgb).resize((cfg.tile, round(rgb.shape[0] * scale)))
            tile_draw = ImageDraw.Draw(tile)
            for rect in sample.rectangles:
                _draw_rect(tile_draw, rect, scale, thick=False)
            action = np.asarray(policy.act(obs), dtype=np.float64)
            _draw_rect(tile_draw, action, scale, thick=True)
            hit = rectangle_match(tuple(action), sample.rectangles)
            tile_draw.text(
                (4, 4),
                "hit" if hit else "miss",
                fill=(0, 160, 0) if hit else (220, 0, 0),
                font=ImageFont.load_default(size=16),
            )
            sheet.paste(tile, (j * (cfg.tile + 4), top + caption - 14))
    cfg.out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(cfg.out)
    return cfg.out


if __name__ == "__main__":
    print(show_predictions(tyro.cli(ShowPredictionsConfig)))
