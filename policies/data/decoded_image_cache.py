"""DecodedImageCache: a dataset's scene images decoded once, resized, in one uint8 array.

Training reads every image once per epoch; decoding a JPEG and resizing it each time costs
more than the rest of the sample's preparation. The cache holds each scene's square image
(centre-cropped as the dataset loader does) at one side length in a memory-mapped ``.npy``
beside the data (``<root>/cache/``, or ``cache_dir``), built on first use with a progress bar.
Its name hashes the scene list and the side, so a dataset that grew gets a new one; a
half-written cache never survives a crash (written under a temporary name, then renamed).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lgrasp_env.datasets import image_path

CACHE_VERSION = 1


def _load_square(path: Path) -> tuple[np.ndarray, float, float]:
    """The image centre-cropped to a square (uint8 H×W×3) and its (x, y) offset."""
    from PIL import Image

    with Image.open(path) as img:
        rgb = np.asarray(img.convert("RGB"))
    h, w = rgb.shape[:2]
    side = min(h, w)
    oy, ox = (h - side) // 2, (w - side) // 2
    return rgb[oy : oy + side, ox : ox + side], float(ox), float(oy)


class DecodedImageCache:
    """``image(scene_id)`` -> (side, side, 3) uint8; ``geometry(scene_id)`` -> (source side,
    x offset, y offset) of the crop, to map labels from source pixels into the cache's."""

    def __init__(
        self,
        root: str | os.PathLike[str],
        scene_ids: Sequence[str],
        side: int,
        cache_dir: str | os.PathLike[str] | None = None,
        progress: bool = True,
    ) -> None:
        if side <= 0:
            raise ValueError(f"side must be > 0, got {side}")
        self.root, self.side = Path(root), int(side)
        self.scene_ids = list(dict.fromkeys(scene_ids))
        digest = hashlib.sha256(
            json.dumps([CACHE_VERSION, side, self.scene_ids]).encode()
        ).hexdigest()[:16]
        folder = Path(cache_dir) if cache_dir is not None else self.root / "cache"
        self.path = folder / f"rgb{side}-{digest}.npy"
        self.meta_path = self.path.with_suffix(".json")
        if not (self.path.exists() and self.meta_path.exists()):
            self._build(progress)
        meta = json.loads(self.meta_path.read_text())
        self._geometry = {
            sid: tuple(g) for sid, g in zip(self.scene_ids, meta["geometry"], strict=True)
        }
        self._row = {sid: i for i, sid in enumerate(self.scene_ids)}
        self.array = np.load(self.path, mmap_mode="r")

    def _build(self, progress: bool) -> None:
        from PIL import Image
        from tqdm import tqdm

        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(self.path.stem + f".tmp{os.getpid()}.npy")
        shape = (len(self.scene_ids), self.side, self.side, 3)
        array = np.lib.format.open_memmap(tmp, mode="w+", dtype=np.uint8, shape=shape)
        geometry = []
        bar = tqdm(self.scene_ids, desc=f"decoding images ({self.side} px)", disable=not progress)
        for row, scene_id in enumerate(bar):
            square, ox, oy = _load_square(image_path(self.root, scene_id))
            source = square.shape[0]
            if source != self.side:
                square = np.asarray(
                    Image.fromarray(square).resize(
                        (self.side, self.side), Image.Resampling.BILINEAR
                    )
                )
            array[row] = square
            geometry.append((float(source), ox, oy))
        array.flush()
        del array
        self.meta_path.write_text(json.dumps({"version": CACHE_VERSION, "geometry": geometry}))
        tmp.replace(self.path)

    def __contains__(self, scene_id: str) -> bool:
        return scene_id in self._row

    def image(self, scene_id: str) -> np.ndarray:
        return self.array[self._row[scene_id]]

    def geometry(self, scene_id: str) -> tuple[float, float, float]:
        return self._geometry[scene_id]  # type: ignore[return-value]
