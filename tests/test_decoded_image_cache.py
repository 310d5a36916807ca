"""The decoded-image cache gives the loader the same samples as decoding every JPEG."""

from __future__ import annotations

import numpy as np
import torch

from policies.data import GraspAnythingDataset
from policies.data.decoded_image_cache import DecodedImageCache
from tests.test_grasp_anything_dataset import _write_bar_layout

INSTRUCTIONS = ["grasp the bar", "the bar on the left", "pick up the white bar"]


def test_cached_items_match_decoded_items(tmp_path) -> None:
    root = _write_bar_layout(tmp_path / "data", INSTRUCTIONS, depth=True, size=160)
    for augment, min_zoom in ((False, 1.0), (True, 1.0), (True, 0.6)):
        plain = GraspAnythingDataset(root, "train", 96, augment, True, seed=3, min_zoom=min_zoom)
        cached = GraspAnythingDataset(
            root, "train", 96, augment, True, seed=3, min_zoom=min_zoom, decoded_cache=True
        )
        assert cached.cache is not None
        for epoch in (0, 1):
            plain.set_epoch(epoch)
            cached.set_epoch(epoch)
            for i in range(len(plain)):
                a, b = plain[i], cached[i]
                assert a["instruction"] == b["instruction"] == cached.instruction(i)
                torch.testing.assert_close(a["grasps"], b["grasps"], atol=1e-4, rtol=0)
                for key in ("pos", "cos", "sin", "width"):
                    torch.testing.assert_close(a[key], b[key])
                # Resizing before or after the 90° turn rounds a few pixels differently.
                rgb_gap = (a["image"][:3] - b["image"][:3]).abs()
                assert float(rgb_gap.max()) <= 3 / 255 and float(rgb_gap.mean()) < 2e-3
                torch.testing.assert_close(a["image"][3], b["image"][3], atol=1e-5, rtol=0)


def test_cache_is_built_once_and_keyed_by_scenes_and_side(tmp_path) -> None:
    root = _write_bar_layout(tmp_path / "data", INSTRUCTIONS, depth=False, size=64)
    first = DecodedImageCache(root, ["00000000", "00000001"], 32, progress=False)
    stamp = first.path.stat().st_mtime_ns
    again = DecodedImageCache(root, ["00000000", "00000001"], 32, progress=False)
    assert again.path == first.path and again.path.stat().st_mtime_ns == stamp
    other = DecodedImageCache(root, ["00000000", "00000001", "00000002"], 32, progress=False)
    assert other.path != first.path and other.image("00000002").shape == (32, 32, 3)
    assert other.geometry("00000002") == (64.0, 0.0, 0.0)
    assert not list(first.path.parent.glob("*.tmp*"))  # nothing half-written left behind
    full = DecodedImageCache(root, ["00000000"], 64, progress=False)
    from PIL import Image

    expected = np.asarray(Image.open(root / "image" / "00000000.jpg").convert("RGB"))
    np.testing.assert_array_equal(full.image("00000000"), expected)
