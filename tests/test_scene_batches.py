"""Scene batches: a scene's samples together, one view per scene and epoch, the image encoders
of GraspMamba, GR-ConvNet and GG-CNN run once per view with the same maps and gradients, exact
resume."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch
from resume_check import crash_then_resume

from lgrasp_env.datasets import parse_stem, write_scene, write_split
from policies.data import (
    GraspAnythingDataset,
    collate_grasp_samples,
    collate_shared_views,
    scene_grouped_order,
)
from policies.text_encoders import build_text_encoder
from policies.train import TrainConfig, train

SIZE = 64
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _two_bar_scene(rng: np.random.Generator) -> tuple[np.ndarray, list[np.ndarray]]:
    """Two axis-aligned bars of different grey, one grasp across each."""
    rgb = np.zeros((SIZE, SIZE, 3), np.uint8)
    rects = []
    for grey, (x, y) in zip((255, 128), rng.uniform(16, 48, size=(2, 2)), strict=True):
        r0, c0 = int(y) - 3, int(x) - 10
        rgb[r0 : r0 + 6, c0 : c0 + 20] = grey
        rects.append(np.array([[x, y, np.pi / 2, 10.0, 6.0]]))
    return rgb, rects


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """Ten scenes; 0-5 name both bars (scene 0's second sample by an image direction), 6-9
    one."""
    root = tmp_path_factory.mktemp("two_bars")
    rng = np.random.default_rng(0)
    stems = []
    for i in range(10):
        rgb, rects = _two_bar_scene(rng)
        second = "pick up the grey bar on the left" if i == 0 else "pick up the grey bar"
        samples = {0: ("pick up the white bar", rects[0]), 1: (second, rects[1])}
        if i >= 6:
            samples = {0: samples[0]}
        stems += write_scene(root, f"{i:08d}", rgb, "two bars", ["white bar", "grey bar"], samples)
    write_split(root, "train", stems)
    write_split(root, "test_seen", stems[:4])
    return root


def _scene(stem: str) -> str:
    return parse_stem(stem)[0]


def test_scene_grouped_order_keeps_scenes_together_and_depends_on_seed_and_epoch():
    stems = [f"{s:08d}_{k}" for s in range(30) for k in range(s % 4 + 1)]
    order = scene_grouped_order(stems, seed=3, epoch=0)
    assert sorted(order) == list(range(len(stems)))
    scenes = [_scene(stems[i]) for i in order]
    runs = [s for j, s in enumerate(scenes) if j == 0 or s != scenes[j - 1]]
    assert len(runs) == 30  # every scene appears as one contiguous run
    assert order == scene_grouped_order(stems, seed=3, epoch=0)
    assert order != scene_grouped_order(stems, seed=3, epoch=1)
    assert order != scene_grouped_order(stems, seed=4, epoch=0)


def test_scene_augment_gives_a_scene_one_view_except_direction_instructions(dataset):
    shared = GraspAnythingDataset(dataset, "train", SIZE, augment=True, scene_augment=True)
    per_sample = GraspAnythingDataset(dataset, "train", SIZE, augment=True)
    views: dict[str, set[str]] = {}
    for i, stem in enumerate(shared.stems):
        item = shared[i]
        views.setdefault(_scene(stem), set()).add(item["view"])
        if stem == "00000000_1":  # "on the left": never rotated
            assert item["view"].split("/")[1] == "0"
    two_sample_scenes = [f"{i:08d}" for i in range(1, 6)]
    assert all(len(views[s]) == 1 for s in two_sample_scenes)
    # Per-sample draws (the default, unchanged) give a scene's samples different views.
    assert any(
        len({per_sample[2 * i]["view"], per_sample[2 * i + 1]["view"]}) == 2
        for i in (1, 2, 3, 4, 5)
    )
    # Equal views are equal images; a new epoch draws new views.
    a, b = shared[2], shared[3]
    assert a["view"] == b["view"] and torch.equal(a["image"], b["image"])
    before = [shared[i]["view"] for i in range(len(shared))]
    shared.set_epoch(1)
    assert [shared[i]["view"] for i in range(len(shared))] != before


def test_collate_shared_views_indexes_each_distinct_view_once(dataset):
    data = GraspAnythingDataset(dataset, "train", SIZE, augment=True, scene_augment=True)
    items = [data[i] for i in range(6)]  # scenes 0, 1, 2: scene 0 has two views
    shared, plain = collate_shared_views(items), collate_grasp_samples(items)
    assert len(shared["image"]) == len({item["view"] for item in items}) == 4
    assert shared["image_index"].tolist() == [0, 1, 2, 2, 3, 3]
    assert torch.equal(shared["image"][shared["image_index"]], plain["image"])
    for key in ("pos", "cos", "sin", "width"):
        assert torch.equal(shared[key], plain[key])
    assert shared["instruction"] == plain["instruction"]


_SHARED_VIEW_MODELS = {
    "graspmamba": {"fusion_dim": 32, "head": "bilinear-half"},
    "graspmamba-nofusion": {"fusion_dim": 32, "head": "bilinear-half"},
    "grconvnet": {"channel_size": 8, "image_size": SIZE},
    "ggcnn": {"image_size": SIZE},
}


@pytest.mark.parametrize("model_name", sorted(_SHARED_VIEW_MODELS))
def test_models_on_shared_views_give_the_same_maps_and_gradients(model_name):
    from policies.models import build_model

    torch.manual_seed(0)
    model = build_model(model_name, in_channels=3, text_dim=16, **_SHARED_VIEW_MODELS[model_name])
    assert model.shares_views
    model.eval()  # BatchNorm on running statistics: batch composition must not matter
    views, text = torch.rand(3, 3, SIZE, SIZE), torch.randn(5, 16)
    index = torch.tensor([2, 0, 0, 1, 2])
    shared, expanded = model(views, text, image_index=index), model(views[index], text)
    for a, b in zip(shared, expanded, strict=True):
        torch.testing.assert_close(a, b)
    params = list(model.parameters())
    grads = [
        torch.autograd.grad(sum(m.square().mean() for m in maps), params)
        for maps in (model(views, text, image_index=index), model(views[index], text))
    ]
    for a, b in zip(*grads, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)


def _cfg(dataset: Path, out: Path, **kw) -> TrainConfig:
    base = {"model": "graspmamba", "fusion_dim": 32, "head": "bilinear-half",
            "image_size": SIZE, "batch_size": 4, "epochs": 2, "threads": 1,
            "val_split": "test_seen", "scene_batches": True}  # fmt: skip
    return TrainConfig(data=dataset, out=out, **{**base, **kw})


def test_training_on_scene_batches_resumes_exactly(dataset, tmp_path):
    encoder = build_text_encoder("minilm")
    straight = tmp_path / "straight"
    best = train(_cfg(dataset, straight), encoder)
    assert best["val_samples"] == 4.0
    # One encode embeds every instruction, then epoch 1 takes 4 train + 1 val encodes;
    # crash in epoch 2's second batch.
    b = crash_then_resume(
        lambda out, **kw: _cfg(dataset, out, **kw), tmp_path / "interrupted", encoder, 8
    )
    a = torch.load(straight / "last.pt", weights_only=False)
    assert a["train_config"]["scene_batches"] is True
    for key, value in a["state_dict"].items():
        torch.testing.assert_close(b["state_dict"][key], value, msg=key)


def test_training_speed_scene_row_runs_fewer_images_than_samples(dataset):
    from benchmarks.models.training_speed import TrainingSpeedConfig, main

    cfg = TrainingSpeedConfig(
        data=dataset, batches=1, warmup=1, batch_size=4, image_size=SIZE,
        rows=("cache+fast", "cache+fast+scenes", "cache+quarter+scenes"),
    )  # fmt: skip
    rows = main(cfg)
    assert rows[0]["images_per_batch"] == 4
    assert 1 <= float(rows[1]["images_per_batch"]) < 4
    assert rows[2]["images_per_batch"] == rows[1]["images_per_batch"]
    baseline = main(dataclasses.replace(cfg, model="ggcnn", rows=("cache", "cache+scenes")))
    assert baseline[0]["images_per_batch"] == 4
    assert baseline[1]["images_per_batch"] == rows[1]["images_per_batch"]


def test_ggcnn_trains_to_the_same_weights_on_shared_views(dataset, tmp_path, monkeypatch):
    # GG-CNN has no BatchNorm, so running its encoder once per view must not change training:
    # the same scene-batch order and augmentation, with and without shared views.
    from policies.models.ggcnn import GGCNNText

    encoder = build_text_encoder("minilm")
    shared = tmp_path / "shared"
    train(_cfg(dataset, shared, model="ggcnn", epochs=1), encoder)
    monkeypatch.setattr(GGCNNText, "shares_views", False)
    expanded = tmp_path / "expanded"
    train(_cfg(dataset, expanded, model="ggcnn", epochs=1), encoder)
    a, b = (torch.load(p / "last.pt", weights_only=False)["state_dict"] for p in (shared, expanded))
    for key, value in a.items():
        torch.testing.assert_close(b[key], value, rtol=1e-4, atol=1e-6, msg=key)
