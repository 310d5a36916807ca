"""GraspAnythingDataset: a torch Dataset over the Grasp-Anything layout with GR-ConvNet targets.

Reads our rendered datasets and real Grasp-Anything downloads alike (depth is ours only).
Each item is one (image, object) sample::

    image        float32 (C, H, W): RGB /255 minus its scalar mean; + depth (clip(d - mean, ±1))
                 as the LAST channel when use_depth, so channels 0..2 are always RGB
    instruction  str (the object name where the layout has no grasp_instructions/)
    pos          float32 (1, H, W): 1 inside the compact rectangles (opening/3 x jaw height)
    cos, sin     float32 (1, H, W): cos 2θ, sin 2θ (background: angle 0, so cos = 1)
    width        float32 (1, H, W): clip(opening, 0, S/2) / (S/2)
    grasps       float32 (N, 5): ground-truth (x, y, θ, w, h) in this item's pixels
    sample_id    str, the stem ``<scene_id>_<obj>``

and with ``masks=True`` (the layout's ``instance_mask/``, see ``instance_mask_targets``)::

    instance_labels  int64 (H, W): 0 = no listed object, k + 1 = the scene's object k
    target_mask      float32 (1, H, W): 1 on this sample's object (labels == obj + 1)

Coordinates are continuous pixels: pixel (r, c) covers [c, c+1) x [r, r+1), as in the env's
pinhole projection. Augmentation (``augment=True``) rotates by k·90° (anticlockwise in the
image, so θ grows by k·π/2) and zooms by a centre crop of U(min_zoom, 1) of the side, both
drawn from ``np.random.default_rng([seed, index, epoch])``; call ``set_epoch`` between epochs
(with ``persistent_workers=False`` so DataLoader workers see it). ``scene_augment=True`` draws
them per scene instead (``[seed, crc32(scene id), epoch]``), so all of a scene's samples see the
same view in an epoch and a scene batch computes its image features once (``scene_batches``).
Every item's ``view`` (str) names its scene and augmentation: equal views, equal images.
Instructions that name an image direction ("on the left", "closest to the robot") are never
rotated: a turned image would make them point at another object. Rectangles whose centre
leaves the image are dropped, as they cannot be predicted there.
"""

from __future__ import annotations

import math
import os
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from PIL import Image
from torch.utils.data import Dataset

from lgrasp_env.datasets import depth_path, image_path, read_sample, read_split
from lgrasp_env.language.referring_expression import mentions_image_direction
from policies.data.instance_mask_targets import augmented_instance_labels, check_instance_masks

TARGET_KEYS = ("pos", "cos", "sin", "width")
MASK_KEYS = ("instance_labels", "target_mask")  # only with masks=True


def rotate_rectangles_90(rects: np.ndarray, size: float, k: int) -> np.ndarray:
    """Rectangles after ``np.rot90(image, k)`` of a ``size``-square image (anticlockwise)."""
    out = np.array(rects, dtype=np.float64).reshape(-1, 5)
    for _ in range(k % 4):
        x, y = out[:, 0].copy(), out[:, 1].copy()
        out[:, 0], out[:, 1] = y, size - x
        out[:, 2] += math.pi / 2
    out[:, 2] = (out[:, 2] + math.pi / 2) % math.pi - math.pi / 2
    return out


def crop_resize_rectangles(
    rects: np.ndarray, box: tuple[float, float, float, float], out_size: int
) -> np.ndarray:
    """Rectangles after cropping the square ``box`` (x0, y0, x1, y1) and resizing to out_size."""
    out = np.array(rects, dtype=np.float64).reshape(-1, 5)
    scale = out_size / (box[2] - box[0])
    out[:, 0] = (out[:, 0] - box[0]) * scale
    out[:, 1] = (out[:, 1] - box[1]) * scale
    out[:, 3:5] *= scale
    return out


def draw_grasp_targets(rects: np.ndarray, size: int) -> dict[str, np.ndarray]:
    """GR-ConvNet targets: fill each compact rectangle (opening/3 x full jaw height).

    Later rectangles overwrite earlier ones. A rectangle too thin to cover any pixel centre
    still marks the pixel holding its centre, so every kept grasp leaves a positive.
    """
    pos = np.zeros((size, size), np.float32)
    ang = np.zeros((size, size), np.float32)
    opening = np.zeros((size, size), np.float32)
    for x, y, a, w, h in np.asarray(rects, dtype=np.float64).reshape(-1, 5):
        half_u, half_v = w / 6.0, h / 2.0
        reach = math.hypot(half_u, half_v) + 1.0
        c0, c1 = max(int(x - reach), 0), min(int(x + reach) + 1, size)
        r0, r1 = max(int(y - reach), 0), min(int(y + reach) + 1, size)
        if c0 >= c1 or r0 >= r1:
            continue
        dx = np.arange(c0, c1)[None, :] + 0.5 - x
        dy = np.arange(r0, r1)[:, None] + 0.5 - y
        along = dx * math.cos(a) - dy * math.sin(a)  # closing axis (cos a, -sin a)
        across = dx * math.sin(a) + dy * math.cos(a)
        inside = (np.abs(along) <= half_u) & (np.abs(across) <= half_v)
        rows, cols = np.nonzero(inside)
        rows, cols = rows + r0, cols + c0
        if rows.size == 0 and 0 <= x < size and 0 <= y < size:
            rows, cols = np.array([int(y)]), np.array([int(x)])
        pos[rows, cols], ang[rows, cols], opening[rows, cols] = 1.0, a, w
    half = size / 2.0
    return {
        "pos": pos,
        "cos": np.cos(2 * ang),
        "sin": np.sin(2 * ang),
        "width": np.clip(opening, 0.0, half) / half,
    }


def _load_square_rgb(path: Path) -> tuple[Image.Image, float, float]:
    """The image centre-cropped to a square (Grasp-Anything is square already), and its offset."""
    img = Image.open(path).convert("RGB")
    w, h = img.size
    side = min(w, h)
    ox, oy = (w - side) // 2, (h - side) // 2
    if (w, h) != (side, side):
        img = img.crop((ox, oy, ox + side, oy + side))
    return img, float(ox), float(oy)


class GraspAnythingDataset(Dataset):
    """(image, object) samples of a split of the Grasp-Anything layout; see the module doc.

    ``split`` is ``"train"``, ``"test_seen"``, ``"test_unseen"``, ``"seen"`` / ``"unseen"``
    (the Grasp-Anything lists), a path to a pickled ``.obj`` stem list, or the stems themselves
    (a list or tuple).
    """

    def __init__(
        self,
        root: str | os.PathLike[str],
        split: str | os.PathLike[str] | Sequence[str] = "train",
        image_size: int = 224,
        augment: bool = False,
        use_depth: bool = False,
        seed: int = 0,
        min_zoom: float = 0.5,
        decoded_cache: bool = False,
        cache_dir: str | os.PathLike[str] | None = None,
        masks: bool = False,
        scene_augment: bool = False,
        resample_instructions: float = 0.0,
    ) -> None:
        """``decoded_cache``: read images from a ``DecodedImageCache`` (decoded once, at the
        smallest side the zoom augmentation needs) instead of decoding every JPEG per item.
        ``masks``: add ``instance_labels`` and ``target_mask`` (augmented as the image).
        ``scene_augment``: one augmentation per scene and epoch, not per sample.
        ``resample_instructions``: the probability that an item's instruction is drawn anew
        each epoch (``InstructionResampler``; 0 keeps the stored ones)."""
        if image_size <= 0:
            raise ValueError(f"image_size must be > 0, got {image_size}")
        if not 0.0 < min_zoom <= 1.0:
            raise ValueError(f"min_zoom must be in (0, 1], got {min_zoom}")
        self.min_zoom = min_zoom
        self.root = Path(root)
        self.stems = (
            [str(s) for s in split] if isinstance(split, list | tuple) else read_split(self.root, split)
        )
        self.image_size, self.augment, self.use_depth, self.seed = (
            image_size,
            augment,
            use_depth,
            seed,
        )
        self.epoch = 0
        self.cache = None
        self.masks = masks
        self.scene_augment = scene_augment
        self.resampler = None
        if resample_instructions > 0:
            from policies.data.instruction_resampling import InstructionResampler

            self.resampler = InstructionResampler(self.root, resample_instructions)
        if masks:
            check_instance_masks(self.root)
        if decoded_cache and self.stems:
            from lgrasp_env.datasets import parse_stem
            from policies.data.decoded_image_cache import DecodedImageCache

            scene_ids = [parse_stem(s)[0] for s in self.stems]
            source = _load_square_rgb(image_path(self.root, scene_ids[0]))[0].size[0]
            side = min(source, math.ceil(image_size / min_zoom)) if augment else image_size
            self.cache = DecodedImageCache(self.root, scene_ids, side, cache_dir)

    def instruction(self, index: int) -> str:
        """The instruction of item ``index`` (cheap: no image or label is read)."""
        stem = self.stems[index]
        path = self.root / "grasp_instructions" / f"{stem}.pkl"
        if path.exists():
            import pickle

            with open(path, "rb") as f:
                return str(pickle.load(f))
        return read_sample(self.root, stem).instruction

    def instruction_texts(self, index: int) -> list[str]:
        """Every instruction item ``index`` can carry: the stored one, then any redrawn ones."""
        stored = self.instruction(index)
        if self.resampler is None:
            return [stored]
        return [stored, *self.resampler.all_instructions(self.stems[index])]

    def set_epoch(self, epoch: int) -> None:
        """Draw fresh augmentations: the per-sample generator is seeded by (seed, index, epoch)."""
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.stems)

    def __getitem__(self, index: int) -> dict[str, Any]:
        stem = self.stems[index]
        sample = read_sample(self.root, stem)
        rects = sample.rectangles.copy()
        if self.cache is not None:
            source, ox, oy = self.cache.geometry(sample.scene_id)
            rgb_source = self.cache.image(sample.scene_id)
            rects[:, 0] -= ox
            rects[:, 1] -= oy
            rects = crop_resize_rectangles(rects, (0.0, 0.0, source, source), self.cache.side)
        else:
            rgb, ox, oy = _load_square_rgb(image_path(self.root, sample.scene_id))
            rgb_source = np.asarray(rgb)
            rects[:, 0] -= ox
            rects[:, 1] -= oy
        side = float(rgb_source.shape[0])

        instruction = sample.instruction
        if self.resampler is not None:
            rng = np.random.default_rng([self.seed, index, self.epoch, 1])
            instruction = self.resampler.instruction(stem, instruction, rng)
        k, zoom = 0, 1.0
        if self.augment:
            draw = zlib.crc32(sample.scene_id.encode()) if self.scene_augment else index
            rng = np.random.default_rng([self.seed, draw, self.epoch])
            k, zoom = int(rng.integers(0, 4)), float(rng.uniform(self.min_zoom, 1.0))
            if mentions_image_direction(instruction):
                k = 0
        crop = zoom * side
        box = ((side - crop) / 2, (side - crop) / 2, (side + crop) / 2, (side + crop) / 2)
        size = self.image_size
        image = self._input_image(sample.scene_id, rgb_source, k, box, (ox, oy))

        rects = crop_resize_rectangles(rotate_rectangles_90(rects, side, k), box, size)
        inside = (
            (rects[:, 0] >= 0) & (rects[:, 0] < size) & (rects[:, 1] >= 0) & (rects[:, 1] < size)
        )
        rects = rects[inside]
        targets = draw_grasp_targets(rects, size)
        item: dict[str, Any] = {
            "image": image,
            "instruction": instruction,
            "view": f"{sample.scene_id}/{k}/{zoom!r}",
        }
        for key in TARGET_KEYS:
            item[key] = torch.from_numpy(targets[key][None].astype(np.float32))
        item["grasps"] = torch.from_numpy(rects.astype(np.float32).reshape(-1, 5))
        item["sample_id"] = stem
        if self.masks:
            labels = augmented_instance_labels(
                self.root, sample.scene_id, k, box, side, (ox, oy), size
            ).astype(np.int64)
            item["instance_labels"] = torch.from_numpy(labels)
            target = (labels == sample.object_index + 1).astype(np.float32)
            item["target_mask"] = torch.from_numpy(target[None])
        return item

    def _input_image(
        self,
        scene_id: str,
        rgb_source: np.ndarray,
        k: int,
        box: tuple[float, float, float, float],
        offset: tuple[float, float],
    ) -> torch.Tensor:
        """The network input (C, H, W) of one view: RGB (+ depth) rotated, cropped, resized."""
        size, side = self.image_size, float(rgb_source.shape[0])
        rgb_arr = np.rot90(rgb_source, k)
        if rgb_arr.shape[0] == size and box == (0.0, 0.0, side, side):
            rgb_arr = rgb_arr.astype(np.float32)  # the cache is already at the input size
        else:
            rgb_arr = np.asarray(
                Image.fromarray(np.ascontiguousarray(rgb_arr)).resize(
                    (size, size), Image.Resampling.BILINEAR, box=box
                ),
                dtype=np.float32,
            )
        channels = [(rgb_arr / 255.0 - (rgb_arr / 255.0).mean()).transpose(2, 0, 1)]
        if self.use_depth:
            depth_box = box
            if self.cache is not None:  # depth keeps the source's pixels
                source = self.cache.geometry(scene_id)[0]
                depth_box = tuple(v * source / side for v in box)
            channels.append(self._depth(scene_id, k, depth_box, *offset)[None])
        return torch.from_numpy(np.concatenate(channels, axis=0).astype(np.float32))

    def _depth(
        self, scene_id: str, k: int, box: tuple[float, ...], ox: float, oy: float
    ) -> np.ndarray:
        path = depth_path(self.root, scene_id)
        if not path.exists():
            raise FileNotFoundError(
                f"use_depth=True but {path} is missing (real Grasp-Anything has no depth/ folder)"
            )
        depth = np.load(path).astype(np.float32)
        side = min(depth.shape)
        r0, c0 = int(oy), int(ox)
        depth = np.rot90(depth[r0 : r0 + side, c0 : c0 + side], k).copy()
        size = self.image_size
        depth = np.asarray(
            Image.fromarray(depth).resize((size, size), Image.Resampling.BILINEAR, box=box),
            dtype=np.float32,
        )
        return np.clip(depth - depth.mean(), -1.0, 1.0)


def collate_grasp_samples(
    samples: Sequence[dict[str, Any]], images: bool = True
) -> dict[str, Any]:
    """Stack image and target maps; keep instructions, ids and (N_i, 5) grasps as lists.
    ``images=False`` leaves the images out (``collate_shared_views`` stacks them its way)."""
    if not samples:
        raise ValueError("collate_grasp_samples needs at least one sample")
    keys = (*(("image",) if images else ()), *TARGET_KEYS, *(k for k in MASK_KEYS if k in samples[0]))
    batch: dict[str, Any] = {key: torch.stack([s[key] for s in samples]) for key in keys}
    batch["instruction"] = [s["instruction"] for s in samples]
    batch["grasps"] = [s["grasps"] for s in samples]
    batch["sample_id"] = [s["sample_id"] for s in samples]
    return batch
