"""GraspAnythingDataset: targets land on the rectangles; augmentation keeps labels consistent."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from lgrasp_env.datasets import write_scene, write_split
from policies.data import (
    GraspAnythingDataset,
    collate_grasp_samples,
    draw_grasp_targets,
    rotate_rectangles_90,
)

RECT = np.array([80.0, 50.0, 0.3, 40.0, 10.0])  # elongated along its closing axis


def _bar_image(rect: np.ndarray, size: int) -> np.ndarray:
    """Black image with the rectangle painted white, so the picture itself carries the label."""
    x, y, a, w, h = rect
    yy, xx = np.mgrid[:size, :size] + 0.5
    along = (xx - x) * math.cos(a) - (yy - y) * math.sin(a)
    across = (xx - x) * math.sin(a) + (yy - y) * math.cos(a)
    bar = (np.abs(along) <= w / 2) & (np.abs(across) <= h / 2)
    return np.repeat((bar * 255).astype(np.uint8)[..., None], 3, axis=-1)


def _blob_pose(mask: np.ndarray) -> tuple[float, float, float]:
    """Centroid (x, y) and principal-axis angle (our convention, mod pi) of a binary mask."""
    rows, cols = np.nonzero(mask)
    x, y = cols + 0.5, rows + 0.5
    cx, cy = x.mean(), y.mean()
    cov = np.cov(np.stack([x - cx, y - cy]))
    vx, vy = np.linalg.eigh(cov)[1][:, -1]
    return cx, cy, math.atan2(-vy, vx)


def _angle_mod_pi(a: float, b: float) -> float:
    return abs((a - b + math.pi / 2) % math.pi - math.pi / 2)


def _write_bar_layout(root, instructions: list[str], depth: bool, size: int = 128):
    """One 128² scene per instruction, each the white RECT bar, all in the train split."""
    stems = []
    for i, instruction in enumerate(instructions):
        stems += write_scene(
            root,
            f"{i:08d}",
            _bar_image(RECT, size),
            "a bar",
            ["white bar"],
            {0: (instruction, [RECT])},
            depth=np.full((size, size), 0.7, np.float32) if depth else None,
        )
    write_split(root, "train", stems)
    return root


@pytest.fixture
def layout(tmp_path):
    return _write_bar_layout(tmp_path, [f"pick up the white bar {i}" for i in range(4)], True)


def test_targets_fill_the_compact_rectangle() -> None:
    t = draw_grasp_targets(np.array([[100.0, 60.0, 0.0, 60.0, 20.0]]), 224)
    rows, cols = np.nonzero(t["pos"])
    # Compact rectangle: opening/3 = 20 px along x, full jaw height 20 px along y.
    assert (cols.min(), cols.max(), rows.min(), rows.max()) == (90, 109, 50, 69)
    assert t["pos"].sum() == 400
    assert np.allclose(t["cos"][rows, cols], 1.0) and np.allclose(t["sin"][rows, cols], 0.0)
    assert np.allclose(t["width"][rows, cols], 60 / 112)
    assert t["cos"][0, 0] == 1.0 and t["width"][0, 0] == 0.0
    rotated = draw_grasp_targets(np.array([[100.0, 60.0, 0.6, 300.0, 20.0]]), 224)
    mask = rotated["pos"] > 0
    assert np.allclose(rotated["sin"][mask], math.sin(1.2), atol=1e-6)
    assert np.allclose(rotated["width"][mask], 1.0)  # opening clipped at S/2


def test_item_contract_and_targets_under_resize(layout) -> None:
    ds = GraspAnythingDataset(layout, "train", image_size=64)
    item = ds[2]
    assert item["image"].shape == (3, 64, 64) and item["image"].dtype == torch.float32
    assert abs(float(item["image"].mean())) < 1e-5  # scalar mean removed
    for key in ("pos", "cos", "sin", "width"):
        assert item[key].shape == (1, 64, 64) and item[key].dtype == torch.float32
    assert item["instruction"] == "pick up the white bar 2"
    assert item["sample_id"] == "00000002_0"
    expected = RECT * [0.5, 0.5, 1, 0.5, 0.5]
    np.testing.assert_allclose(item["grasps"].numpy(), [expected], atol=1e-5)
    cx, cy, _ = _blob_pose(item["pos"][0].numpy() > 0)
    assert (cx, cy) == pytest.approx(tuple(expected[:2]), abs=0.6)


def test_rotate_rectangles_90_follows_np_rot90() -> None:
    image = _bar_image(RECT, 128)[..., 0] > 0
    for k in range(4):
        (moved,) = rotate_rectangles_90(RECT[None], 128, k)
        cx, cy, angle = _blob_pose(np.rot90(image, k))
        assert (cx, cy) == pytest.approx((moved[0], moved[1]), abs=0.5)
        assert _angle_mod_pi(angle, moved[2]) < 0.02
        assert _angle_mod_pi(moved[2], RECT[2] + k * math.pi / 2) < 1e-9
    (once,) = rotate_rectangles_90(RECT[None], 128, 1)
    assert (once[0], once[1]) == pytest.approx((RECT[1], 128 - RECT[0]))


def test_augmentation_keeps_image_and_labels_consistent(layout) -> None:
    ds = GraspAnythingDataset(layout, "train", image_size=96, augment=True, seed=3)
    angles, quadrants = set(), set()
    for epoch in range(3):
        ds.set_epoch(epoch)
        for index in range(len(ds)):
            item = ds[index]
            (g,) = item["grasps"].numpy()
            bright = item["image"][0].numpy() > 0.2
            cx, cy, angle = _blob_pose(bright)
            assert (cx, cy) == pytest.approx((g[0], g[1]), abs=1.0)
            assert _angle_mod_pi(angle, g[2]) < 0.05
            assert 40 * 96 / 128 <= g[3] <= 40 * 96 / 64 + 1e-3  # zoom in U(0.5, 1)
            px, py, _ = _blob_pose(item["pos"][0].numpy() > 0)
            assert (px, py) == pytest.approx((g[0], g[1]), abs=1.0)
            angles.add(round(float(g[2]), 3))
            quadrants.add((bool(g[0] > 48), bool(g[1] > 48)))
    # Several k·90° rotations were drawn: the bar visits >= 3 quadrants in both orientations.
    assert len(quadrants) >= 3 and len(angles) == 2
    ds.set_epoch(1)
    a, b = ds[1], ds[1]
    assert torch.equal(a["image"], b["image"]) and torch.equal(a["grasps"], b["grasps"])
    ds.set_epoch(2)
    assert not torch.equal(a["grasps"], ds[1]["grasps"])


def test_depth_channel_and_missing_depth(layout) -> None:
    ds = GraspAnythingDataset(layout, "train", image_size=64, use_depth=True)
    image = ds[0]["image"]
    assert image.shape == (4, 64, 64)
    assert torch.allclose(image[3], torch.zeros(64, 64), atol=1e-5)  # constant depth, mean 0
    (layout / "depth" / "00000000.npy").unlink()
    with pytest.raises(FileNotFoundError, match="use_depth=True"):
        ds[0]


def test_collate_stacks_maps_and_lists_the_rest(layout) -> None:
    ds = GraspAnythingDataset(layout, "train", image_size=32)
    batch = collate_grasp_samples([ds[0], ds[3]])
    assert batch["image"].shape == (2, 3, 32, 32) and batch["pos"].shape == (2, 1, 32, 32)
    assert batch["sample_id"] == ["00000000_0", "00000003_0"]
    assert len(batch["grasps"]) == 2 and batch["grasps"][1].shape == (1, 5)
    loader = torch.utils.data.DataLoader(ds, batch_size=4, collate_fn=collate_grasp_samples)
    assert next(iter(loader))["image"].shape == (4, 3, 32, 32)


def test_reads_a_base_grasp_anything_layout_without_depth_or_instructions(layout) -> None:
    import shutil

    shutil.rmtree(layout / "depth")
    shutil.rmtree(layout / "grasp_instructions")
    item = GraspAnythingDataset(layout, layout / "split" / "lgrasp" / "train.obj")[1]
    assert item["instruction"] == "white bar"  # the object name, as LGD queries it
    assert item["image"].shape == (3, 224, 224) and item["grasps"].shape == (1, 5)


def test_min_zoom_one_keeps_the_camera_scale_and_relations_are_never_rotated(tmp_path) -> None:
    _write_bar_layout(tmp_path, ["grasp the bar on the left", "grasp the white bar"] * 4, False)
    ds = GraspAnythingDataset(tmp_path, "train", image_size=128, augment=True, min_zoom=1.0)
    rotated_plain = False
    for epoch in range(3):
        ds.set_epoch(epoch)
        for index in range(len(ds)):
            item = ds[index]
            (g,) = item["grasps"].numpy()
            assert g[3] == pytest.approx(RECT[3], rel=1e-6)  # no zoom: same opening
            if "left" in item["instruction"]:
                assert g == pytest.approx(RECT, abs=1e-5)  # "left" must stay left
            else:
                rotated_plain |= bool(np.abs(g[:2] - RECT[:2]).max() > 1.0)
    assert rotated_plain  # the others were rotated
    with pytest.raises(ValueError, match="min_zoom"):
        GraspAnythingDataset(tmp_path, "train", min_zoom=0.0)
