"""Grasp-Anything layout: write/read round trip, θ sign convention, stems, manifest, orphans."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
import torch
from PIL import Image

from lgrasp_env.datasets import (
    append_manifest,
    parse_stem,
    read_grasp_rows,
    read_manifest,
    read_sample,
    read_split,
    remove_orphans,
    write_scene,
    write_split,
)
from lgrasp_env.exceptions import UnknownNameError
from lgrasp_env.grasp import Grasp


def _rgb(size: int = 64) -> np.ndarray:
    yy, xx = np.mgrid[:size, :size]
    return np.stack([xx * 4, yy * 4, np.full_like(xx, 128)], axis=-1).astype(np.uint8)


def test_round_trip_with_object_index_above_ten(tmp_path) -> None:
    names = [f"object {i}" for i in range(12)]
    rects_11 = [Grasp(30.0, 20.0, math.radians(30), 24.0, 10.0), Grasp(5.0, 6.0, -0.5, 8.0, 4.0)]
    rects_1 = np.array([[10.0, 40.0, -1.2, 16.0, 8.0]])
    depth = np.linspace(0.5, 0.9, 64 * 64, dtype=np.float32).reshape(64, 64)
    stems = write_scene(
        tmp_path,
        "00000007",
        _rgb(),
        "a table with twelve things",
        names,
        {11: ("pick up object 11", rects_11), 1: ("grab object 1", rects_1)},
        depth=depth,
    )
    assert stems == ["00000007_1", "00000007_11"]

    # Files are where Grasp-Anything loaders look, in their formats.
    assert Image.open(tmp_path / "image" / "00000007.jpg").size == (64, 64)
    np.testing.assert_array_equal(np.load(tmp_path / "depth" / "00000007.npy"), depth)
    with open(tmp_path / "scene_description" / "00000007.pkl", "rb") as f:
        assert pickle.load(f) == ("a table with twelve things", names)
    with open(tmp_path / "grasp_instructions" / "00000007_11.pkl", "rb") as f:
        assert pickle.load(f) == "pick up object 11"
    rows = torch.load(tmp_path / "grasp_label_positive" / "00000007_11.pt")
    assert rows.dtype == torch.float32 and rows.shape == (2, 6)
    # θ° = -degrees(angle): an anticlockwise-in-image 30° grasp is stored as -30.
    np.testing.assert_allclose(rows[0].numpy(), [1.0, 30.0, 20.0, 24.0, 10.0, -30.0], atol=1e-5)

    sample = read_sample(tmp_path, "00000007_11")
    assert (sample.scene_id, sample.object_index) == ("00000007", 11)
    assert sample.object_name == "object 11" and sample.instruction == "pick up object 11"
    expected = np.array([g.to_action() for g in rects_11])
    np.testing.assert_allclose(sample.rectangles, expected, atol=1e-5)
    restored = Grasp.from_grasp_anything_row(read_grasp_rows(tmp_path, "00000007_11")[0])
    assert restored.angle == pytest.approx(math.radians(30), abs=1e-6)
    np.testing.assert_allclose(read_sample(tmp_path, "00000007_1").rectangles, rects_1, atol=1e-5)


def test_instruction_falls_back_to_object_name(tmp_path) -> None:
    # A base Grasp-Anything download has no grasp_instructions/ folder.
    write_scene(
        tmp_path, "abc", _rgb(), "scene", ["mug", "pen"], {1: ("x", [Grasp(1, 1, 0, 2, 2)])}
    )
    (tmp_path / "grasp_instructions" / "abc_1.pkl").unlink()
    assert read_sample(tmp_path, "abc_1").instruction == "pen"


def test_parse_stem_splits_at_last_underscore() -> None:
    assert parse_stem("00000012_10") == ("00000012", 10)
    assert parse_stem("a_b_c_3") == ("a_b_c", 3)
    with pytest.raises(ValueError, match="not '<scene_id>_<object_index>'"):
        parse_stem("noindex")
    with pytest.raises(ValueError, match="'s_x'"):
        parse_stem("s_x")


def test_splits_round_trip_sorted_and_unknown_names(tmp_path) -> None:
    write_split(tmp_path, "train", ["b_1", "a_0", "a_10"])
    assert read_split(tmp_path, "train") == ["a_0", "a_10", "b_1"]
    assert (tmp_path / "split" / "lgrasp" / "train.obj").exists()
    write_split(tmp_path, "unseen", ["c_0"])
    path = tmp_path / "split" / "grasp-anything" / "unseen.obj"
    assert read_split(tmp_path, path) == ["c_0"]
    with pytest.raises(UnknownNameError, match="test_unseen"):
        read_split(tmp_path, "validation")
    with pytest.raises(FileNotFoundError, match="test_seen"):
        read_split(tmp_path, "test_seen")


def test_manifest_drops_torn_line_and_orphans_are_removed(tmp_path) -> None:
    for sid in ("s1", "s2"):
        write_scene(tmp_path, sid, _rgb(), "t", ["a"], {0: ("pick a", [Grasp(1, 1, 0, 2, 2)])})
    append_manifest(tmp_path, {"id": "s1", "seed": 1})
    with open(tmp_path / "manifest.jsonl", "a") as f:
        f.write('{"id": "s2", "se')  # killed mid-write
    assert [r["id"] for r in read_manifest(tmp_path, repair=True)] == ["s1"]
    append_manifest(tmp_path, {"id": "s3", "seed": 3})
    assert [r["id"] for r in read_manifest(tmp_path)] == ["s1", "s3"]

    removed = remove_orphans(tmp_path, ["s1"])
    assert sorted(p.name for p in removed) == ["s2.jpg", "s2.pkl", "s2_0.pkl", "s2_0.pt"]
    assert read_sample(tmp_path, "s1_0").instruction == "pick a"
    assert not (tmp_path / "image" / "s2.jpg").exists()


def test_show_dataset_draws_jaws_and_opening_edges(tmp_path) -> None:
    from benchmarks.show_dataset import JAW_COLOUR, OPENING_COLOUR, ShowDatasetArgs, show_dataset

    black = np.zeros((100, 100, 3), np.uint8)
    grasp = Grasp(50.0, 40.0, 0.0, 60.0, 20.0)  # jaws at x = 20 and 80, opening edges at y = 30, 50
    stems = [
        write_scene(tmp_path, f"s{i}", black, "t", ["a"], {0: ("pick a", [grasp])})[0]
        for i in range(3)
    ]
    write_split(tmp_path, "train", stems)
    out = show_dataset(
        ShowDatasetArgs(data=tmp_path, out=tmp_path / "grid.png", num=3, cols=2, tile=200)
    )
    grid = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert grid.shape[1] == 2 * 204 and grid.shape[0] > 2 * 200
    # Tile scale is 2: the left jaw runs along x = 40, the top opening edge along y = 60.
    assert np.abs(grid[80, 40] - JAW_COLOUR).max() < 60
    assert np.abs(grid[60, 100] - OPENING_COLOUR).max() < 60
    assert grid[80, 100].max() < 30  # inside the rectangle the image stays black
