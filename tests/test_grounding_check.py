"""benchmarks.models.grounding_check: which object the top-1 grasp lands on, with the sample's
own instruction and with another object's, on real scenes with instance masks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scanned_clutter import make_scanned_clutter

from benchmarks.models.grounding_check import (
    GroundingConfig,
    check,
    label_at,
    markdown,
    markdown_by_expression,
    scene_partners,
)
from lgrasp_env.datasets import write_instance_mask, write_scene, write_split

pytestmark = pytest.mark.usefixtures("one_torch_thread")
SIZE = 64
# The hand-made scenes below have no depth image: a model that reads RGB only.
RGB_MODEL = "ggcnn-rgb"


def test_partners_pair_each_sample_with_the_next_of_its_scene():
    stems = ["a_0", "b_0", "a_1", "c_0", "a_2", "c_1"]
    # Scene a (0, 2, 4) cycles, c (3, 5) swaps, b has one sample and is left out.
    assert scene_partners(stems) == [(0, 2), (2, 4), (3, 5), (4, 0), (5, 3)]
    assert scene_partners(["a_0", "b_0"]) == []


def test_label_lookup_uses_continuous_pixels_and_clips_to_the_image():
    labels = np.zeros((4, 4), dtype=np.int64)
    labels[1, 2] = 7  # pixel (r=1, c=2) covers x in [2, 3), y in [1, 2)
    assert label_at(labels, 2.0, 1.0) == 7
    assert label_at(labels, 2.99, 1.99) == 7
    assert label_at(labels, 3.0, 1.5) == 0
    labels[3, 0] = 5
    assert label_at(labels, -2.0, 9.0) == 5  # off the image: the nearest edge pixel


def _two_block_dataset(root: Path, scenes: int = 4) -> Path:
    """Scenes of a red and a blue block, each named by its colour, with instance masks."""
    rng = np.random.default_rng(0)
    stems = []
    for i in range(scenes):
        rgb = np.full((SIZE, SIZE, 3), 90, dtype=np.uint8)
        labels = np.zeros((SIZE, SIZE), dtype=np.uint8)
        left = rng.integers(6, 14)
        boxes = [(16, left), (40, left + 26)]  # (row, col) of each 12x12 block's corner
        samples = {}
        for k, ((r, c), colour) in enumerate(
            zip(boxes, ((220, 30, 30), (30, 30, 220)), strict=True)
        ):
            rgb[r : r + 12, c : c + 12] = colour
            labels[r : r + 12, c : c + 12] = k + 1
            rects = np.array([[c + 6.0, r + 6.0, 0.0, 10.0, 5.0]])
            samples[k] = (f"pick up the {('red', 'blue')[k]} block", rects)
        scene_id = f"{i:08d}"
        stems += write_scene(
            root, scene_id, rgb, "two blocks", ["red block", "blue block"], samples
        )
        write_instance_mask(root, scene_id, labels)
    write_split(root, "test_seen", stems)
    return root


def test_shares_partition_the_samples_and_chance_counts_the_objects_in_view(tmp_path):
    data = _two_block_dataset(tmp_path / "blocks")
    cfg = GroundingConfig(data=data, models=(RGB_MODEL,), splits=("test_seen",), threads=1)
    (row,) = check(cfg)
    shares = row["test_seen"]
    assert shares["n"] == 8  # every sample of a two-object scene, once
    assert shares["on_target"] + shares["on_other"] + shares["on_nothing"] == pytest.approx(1.0)
    assert 0.0 <= shares["same_pick"] <= 1.0 - shares["on_nothing"]
    assert shares["chance"] == pytest.approx(0.5)  # two listed objects in every view
    table = markdown([row], cfg.splits)
    assert f"| {RGB_MODEL} | test_seen |" in table and "| 8 |" in table
    # No manifest, so no scene reads back into its objects: one "unknown" kind holds them all.
    assert shares["by_expression"] == {"unknown": {"on_target": shares["on_target"], "n": 8}}
    kinds = markdown_by_expression([row], cfg.splits)
    assert kinds.splitlines()[-1].startswith(f"| {RGB_MODEL} | test_seen | — | — | — | — | — | ")


def test_a_prediction_on_the_object_that_fills_the_view_is_scored_by_its_instruction(tmp_path):
    """A mat (object 1) covers the uniform image but a coin (object 0) and a cup (object 2,
    listed without a sample), so every top-1 centre lands on the mat: right for the mat's
    sample, another object for the coin's, and the two instructions make the same pick."""
    root = tmp_path / "fill"
    stems = []
    for i in range(3):
        rgb = np.full((SIZE, SIZE, 3), 128, dtype=np.uint8)
        labels = np.full((SIZE, SIZE), 2, dtype=np.uint8)
        labels[30:34, 30:34] = 1
        labels[8:12, 8:12] = 3
        rects = np.array([[32.0, 32.0, 0.0, 10.0, 5.0]])
        samples = {0: ("pick up the coin", rects), 1: ("pick up the mat", rects)}
        stems += write_scene(root, f"{i:08d}", rgb, "a mat", ["coin", "mat", "cup"], samples)
        write_instance_mask(root, f"{i:08d}", labels)
    write_split(root, "test_seen", stems)
    cfg = GroundingConfig(data=root, models=(RGB_MODEL,), splits=("test_seen",), threads=1)
    shares = check(cfg)[0]["test_seen"]
    assert shares["n"] == 6
    assert (shares["on_target"], shares["on_other"], shares["on_nothing"]) == (0.5, 0.5, 0.0)
    assert shares["same_pick"] == 1.0
    assert shares["chance"] == pytest.approx(1 / 3)
    assert shares["alone_n"] == 0 and shares["alone_on_object"] is None


def test_a_lone_object_filling_the_view_is_found(tmp_path):
    """Views of one listed object (a mat covering all but a corner): objectness only."""
    root = tmp_path / "alone"
    stems = []
    for i in range(3):
        labels = np.ones((SIZE, SIZE), dtype=np.uint8)
        labels[:6, :6] = 0
        rects = np.array([[32.0, 32.0, 0.0, 10.0, 5.0]])
        rgb = np.full((SIZE, SIZE, 3), 128, dtype=np.uint8)
        stems += write_scene(root, f"{i:08d}", rgb, "a mat", ["mat"], {0: ("the mat", rects)})
        write_instance_mask(root, f"{i:08d}", labels)
    write_split(root, "test_seen", stems)
    cfg = GroundingConfig(data=root, models=(RGB_MODEL,), splits=("test_seen",), threads=1)
    (row,) = check(cfg)
    shares = row["test_seen"]
    assert (shares["alone_on_object"], shares["alone_n"], shares["n"]) == (1.0, 3, 0)
    assert shares["on_target"] is None
    assert f"| {RGB_MODEL} | test_seen | — |" in markdown([row], cfg.splits)


def test_the_committed_graspmamba_follows_the_instruction_in_seen_clutter(tmp_path):
    """Real scenes (make_dataset, scanned seen objects, cluttered): the committed GraspMamba
    lands on the named object well above chance, and another object's instruction in the same
    image mostly picks another object."""
    data = make_scanned_clutter(tmp_path / "clutter", 24, 224, seed=3)
    cfg = GroundingConfig(data=data, models=("graspmamba",), splits=("test_seen",), threads=1)
    shares = check(cfg)[0]["test_seen"]
    assert shares["n"] >= 20
    assert shares["on_target"] > shares["chance"] + 0.2
    assert shares["same_pick"] <= 0.25
    # Every instruction is read back as one of the env's expressions of its target.
    kinds = shares["by_expression"]
    assert "unknown" not in kinds and "name" in kinds
    assert sum(k["n"] for k in kinds.values()) == shares["n"]
    hits = sum(k["on_target"] * k["n"] for k in kinds.values())
    assert hits / shares["n"] == pytest.approx(shares["on_target"])


def test_a_split_without_multi_object_scenes_is_refused(tmp_path):
    from tiny_grasp_dataset import write_bar_dataset

    data = write_bar_dataset(tmp_path / "bars")
    for scene in range(8):
        write_instance_mask(data, f"{scene:08d}", np.zeros((SIZE, SIZE), dtype=np.uint8))
    cfg = GroundingConfig(data=data, models=(RGB_MODEL,), splits=("test_seen",), threads=1)
    with pytest.raises(
        ValueError, match="no scene naming two or more objects and no view of a single"
    ):
        check(cfg)


def test_a_dataset_without_masks_names_the_backfill_command(tmp_path):
    from tiny_grasp_dataset import write_bar_dataset

    data = write_bar_dataset(tmp_path / "bars")
    cfg = GroundingConfig(data=data, models=(RGB_MODEL,), splits=("test_seen",), threads=1)
    with pytest.raises(Exception, match="add_instance_masks"):
        check(cfg)


@pytest.mark.parametrize(
    "field, value", [("max_samples", 0), ("batch_size", 0), ("threads", -1), ("models", ())]
)
def test_bad_settings_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        GroundingConfig(data=Path("unused"), **{field: value})


def test_a_generative_model_is_refused_before_any_model_runs():
    # The data path does not exist: running ggcnn first would fail on it instead.
    cfg = GroundingConfig(data=Path("no-such-dataset"), models=("ggcnn", "lgd"), threads=1)
    with pytest.raises(ValueError, match="lgd: generative"):
        check(cfg)


def test_the_cli_reports_a_bad_dataset_in_one_line(tmp_path):
    import subprocess
    import sys

    root = Path(__file__).resolve().parent.parent
    missing = subprocess.run(
        [sys.executable, "-m", "benchmarks.models.grounding_check", "--data", str(tmp_path)],
        cwd=root, capture_output=True, text=True,
    )  # fmt: skip
    assert missing.returncode == 2 and "Traceback" not in missing.stderr
    assert "add_instance_masks" in missing.stderr
