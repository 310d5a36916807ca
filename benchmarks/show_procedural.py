"""Picture grid of generated objects and cluttered scenes: ``docs/procedural_objects.png``.

``python -m benchmarks.show_procedural --count 32 --scenes 2``: objects 0..count-1 of the
procedural set (seed 0), each alone in the Single env's camera, cropped around it, then
cluttered scenes; labelled with each object's name.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class ShowArgs:
    out: Path = Path("docs/procedural_objects.png")
    """Where the grid goes."""
    count: int = 32
    """Objects shown (the first indices of the set)."""
    scenes: int = 2
    """Cluttered scenes appended (seeds 0..scenes-1)."""
    columns: int = 8
    """Tiles per row."""


def main(args: ShowArgs) -> None:
    import gymnasium as gym
    from PIL import Image, ImageDraw

    import lgrasp_env  # noqa: F401
    from lgrasp_env.objects.object_set import load_object_set

    objects = load_object_set("procedural", pool_size=args.count)
    env = gym.make("LangGrasp-Single-v0", object_set=objects, image_size=320).unwrapped
    tiles = []
    for index, obj in enumerate(objects.objects):
        env.object_pool = (obj,)  # show exactly this object
        env.reset(seed=index)
        rgb = env.rgb
        y, x = 160, 160
        mask = env.segmentation() == env.scene.instances[0].body_id
        rows, cols = np.nonzero(mask)
        if len(rows):
            y, x = int(rows.mean()), int(cols.mean())
        crop = rgb[max(0, y - 60) : y + 60, max(0, x - 60) : x + 60]
        tiles.append((Image.fromarray(np.ascontiguousarray(crop)).resize((160, 160)), obj.name))
    env.close()
    scene_env = gym.make("LangGrasp-Cluttered-v0", object_set=objects, image_size=320)
    scenes = []
    for seed in range(args.scenes):
        obs, _ = scene_env.reset(seed=seed)
        scenes.append((Image.fromarray(obs["rgb"]).resize((320, 320)), obs["instruction"]))
    scene_env.close()

    rows = -(-len(tiles) // args.columns)
    width = 160 * args.columns
    sheet = Image.new("RGB", (width, rows * 180 + (340 if scenes else 0)), "white")
    draw = ImageDraw.Draw(sheet)
    for i, (tile, name) in enumerate(tiles):
        x, y = 160 * (i % args.columns), 180 * (i // args.columns)
        sheet.paste(tile, (x, y))
        draw.text((x + 4, y + 163), name[:28], fill="black")
    for i, (image, text) in enumerate(scenes):
        x, y = 330 * i, rows * 180
        sheet.paste(image, (x, y))
        draw.text((x + 4, y + 323), text[:52], fill="black")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    import tyro

    main(tyro.cli(ShowArgs))
