"""Training data for learned policies: a torch Dataset over the Grasp-Anything layout."""

from __future__ import annotations

from policies.data.grasp_anything_dataset import (
    GraspAnythingDataset,
    collate_grasp_samples,
    crop_resize_rectangles,
    draw_grasp_targets,
    rotate_rectangles_90,
)
from policies.data.holdout_split import holdout_scenes
from policies.data.instruction_resampling import InstructionResampler
from policies.data.scene_batches import collate_shared_views, scene_grouped_order

__all__ = [
    "GraspAnythingDataset",
    "InstructionResampler",
    "collate_grasp_samples",
    "collate_shared_views",
    "crop_resize_rectangles",
    "draw_grasp_targets",
    "holdout_scenes",
    "rotate_rectangles_90",
    "scene_grouped_order",
]
