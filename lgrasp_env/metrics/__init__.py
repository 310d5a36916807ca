"""Grasp metrics: the rectangle metric (IoU > 0.25 and angle error <= 30 degrees)."""

from __future__ import annotations

from lgrasp_env.metrics.rectangle_metric import (
    DEFAULT_ANGLE_THRESHOLD,
    DEFAULT_IOU_THRESHOLD,
    IOU_METHODS,
    angle_difference,
    as_rectangles,
    evaluate_predictions,
    polygon_to_rectangle,
    rectangle_iou,
    rectangle_match,
    rectangle_to_polygon,
    seen_unseen_h,
)

__all__ = [
    "DEFAULT_ANGLE_THRESHOLD",
    "DEFAULT_IOU_THRESHOLD",
    "IOU_METHODS",
    "angle_difference",
    "as_rectangles",
    "evaluate_predictions",
    "polygon_to_rectangle",
    "rectangle_iou",
    "rectangle_match",
    "rectangle_to_polygon",
    "seen_unseen_h",
]
