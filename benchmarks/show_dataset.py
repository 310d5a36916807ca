"""Visual check of a Grasp-Anything-layout dataset: ``python -m benchmarks.show_dataset``.

Draws a grid of samples, each image with all its ground-truth rectangles (jaw edges in one
colour, opening edges in another) and its instruction underneath, and saves it as a PNG.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lgrasp_env.datasets import image_path, read_sample, read_split
from lgrasp_env.metrics import rectangle_to_polygon

JAW_COLOUR = (255, 40, 40)  # the two finger plates
OPENING_COLOUR = (40, 200, 255)  # the edges along the closing axis


@dataclass(frozen=True)
class ShowDatasetArgs:
    """Save a PNG grid of dataset samples with their rectangles and instructions."""

    data: Path
    """Dataset root (our layout or a Grasp-Anything download)."""
    out: Path = Path("docs/dataset_samples.png")
    """Output PNG."""
    split: str = "train"
    """Split name (train, test_seen, test_unseen, seen, unseen) or a path to a .obj list."""
    num: int = 12
    """Number of samples shown."""
    cols: int = 4
    """Grid columns."""
    tile: int = 320
    """Side of each image tile in pixels."""
    seed: int = 0
    """Which samples: a random choice with this seed (negative: the first ``num``)."""


def draw_sample(data: Path, stem: str, tile: int, text_height: int):
    """One tile: the image with the sample's rectangles, its instruction below."""
    from PIL import Image, ImageDraw, ImageFont

    sample = read_sample(data, stem)
    image = Image.open(image_path(data, sample.scene_id)).convert("RGB")
    scale = tile / image.size[0]
    image = image.resize((tile, round(image.size[1] * scale)), Image.Resampling.BILINEAR)
    canvas = Image.new("RGB", (tile, image.size[1] + text_height), (255, 255, 255))
    canvas.paste(image, (0, 0))
    draw = ImageDraw.Draw(canvas)
    width = max(1, round(tile / 150))
    for corners in np.asarray(rectangle_to_polygon(sample.rectangles)).reshape(-1, 4, 2):
        p = [tuple(c) for c in corners * scale]
        draw.line([p[0], p[1]], fill=OPENING_COLOUR, width=width)
        draw.line([p[3], p[2]], fill=OPENING_COLOUR, width=width)
        draw.line([p[1], p[2]], fill=JAW_COLOUR, width=width + 1)
        draw.line([p[3], p[0]], fill=JAW_COLOUR, width=width + 1)
    font = ImageFont.load_default(size=max(10, tile // 24))
    caption = f"{stem} ({len(sample.rectangles)} grasps)\n" + "\n".join(
        textwrap.wrap(sample.instruction, width=max(16, tile // 6))[:3]
    )
    draw.multiline_text((4, image.size[1] + 2), caption, fill=(0, 0, 0), font=font)
    return canvas


def show_dataset(args: ShowDatasetArgs) -> Path:
    from PIL import Image

    stems = read_split(args.data, args.split)
    if not stems:
        raise ValueError(f"split {args.split!r} of {args.data} has no samples")
    count = min(args.num, len(stems))
    if args.seed >= 0:
        picks = np.random.default_rng(args.seed).choice(len(stems), size=count, replace=False)
        stems = [stems[i] for i in sorted(picks)]
    else:
        stems = stems[:count]
    text_height = max(10, args.tile // 24) * 4 + 8
    tiles = [draw_sample(args.data, stem, args.tile, text_height) for stem in stems]
    cols = min(args.cols, len(tiles))
    rows = -(-len(tiles) // cols)
    tile_h = max(t.size[1] for t in tiles)
    grid = Image.new("RGB", (cols * (args.tile + 4), rows * (tile_h + 4)), (255, 255, 255))
    for i, tile in enumerate(tiles):
        grid.paste(tile, ((i % cols) * (args.tile + 4), (i // cols) * (tile_h + 4)))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    grid.save(args.out)
    return args.out


def main() -> None:
    import tyro

    print(show_dataset(tyro.cli(ShowDatasetArgs, prog="python -m benchmarks.show_dataset")))


if __name__ == "__main__":
    main()
