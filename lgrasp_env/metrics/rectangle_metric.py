"""The rectangle-grasp metric: IoU of rotated rectangles with an angle gate, and accuracy.

Rectangles are ``(x, y, angle, width, height)`` in pixels and radians, the env's action order
and :class:`lgrasp_env.Grasp`'s convention: the closing axis points along ``(cos a, -sin a)``
in ``(x, y-down)``, ``width`` is the opening along it, ``height`` the jaw size across it.

A prediction matches when, for ANY ground truth, the angle error modulo pi is at most 30 degrees
and the IoU is strictly above 0.25 (GR-ConvNet's ``calculate_iou_match``). Two IoUs exist:

* ``method="polygon"`` (default): the exact area IoU of the two rotated rectangles, by convex
  polygon clipping. It does not depend on the pixel grid.
* ``method="pixel"``: the official rasterised IoU, counting integer pixel points inside each
  rectangle (as ``skimage.draw.polygon`` does), with coordinates clipped at >= 0. It differs
  from the exact value by a boundary term, noticeable only for rectangles a few pixels wide.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
import numpy.typing as npt

from lgrasp_env.exceptions import UnknownNameError
from lgrasp_env.grasp import Grasp

RectangleLike = Grasp | npt.ArrayLike
IouMethod = Literal["polygon", "pixel"]
IOU_METHODS: tuple[str, ...] = ("polygon", "pixel")
DEFAULT_IOU_THRESHOLD = 0.25
DEFAULT_ANGLE_THRESHOLD = math.radians(30)
# Float slack so that a difference of exactly 30 degrees passes the gate despite rounding.
_ANGLE_EPS = 1e-9


def as_rectangles(rects: RectangleLike | Sequence[RectangleLike]) -> np.ndarray:
    """Any rectangle(s) (a Grasp, a 5-vector, a list of either, an (N, 5) array) as (N, 5)."""
    if isinstance(rects, Grasp):
        return rects.to_action().astype(np.float64)[None]
    if isinstance(rects, Sequence) and len(rects) > 0 and isinstance(rects[0], Grasp):
        return np.stack([g.to_action() for g in rects]).astype(np.float64)
    arr = np.asarray(rects, dtype=np.float64)
    if arr.size == 0:
        return arr.reshape(0, 5)
    if arr.shape[-1] != 5 or arr.ndim > 2:
        raise ValueError(
            f"a rectangle has 5 fields (x, y, angle, width, height); got shape {arr.shape}"
        )
    return arr.reshape(-1, 5)


def rectangle_to_polygon(rect: RectangleLike) -> np.ndarray:
    """(4, 2) corners ``(x, y)`` in order around the rectangle (same order as ``Grasp.corners``).

    Corners 0→1 and 3→2 run along the closing axis (the opening edges); 1→2 and 3→0 are the
    jaws. Given an (N, 5) array, returns (N, 4, 2).
    """
    r = as_rectangles(rect)
    x, y, a, w, h = r.T
    u = np.stack([np.cos(a), -np.sin(a)], axis=-1) * (w / 2)[:, None]
    v = np.stack([np.sin(a), np.cos(a)], axis=-1) * (h / 2)[:, None]
    c = np.stack([x, y], axis=-1)
    corners = np.stack([c - u - v, c + u - v, c + u + v, c - u + v], axis=1)
    return corners[0] if _is_single(rect) else corners


def _is_single(rect: object) -> bool:
    if isinstance(rect, Grasp):
        return True
    if isinstance(rect, Sequence) and len(rect) > 0 and isinstance(rect[0], Grasp):
        return False
    return np.ndim(rect) == 1


def polygon_to_rectangle(corners: npt.ArrayLike) -> np.ndarray:
    """Inverse of :func:`rectangle_to_polygon`: ``(x, y, angle, width, height)``.

    ``width`` = ``|p1 - p0|``, ``height`` = ``|p2 - p1|``, the angle of ``p1 - p0`` wrapped to
    [-pi/2, pi/2), the centre the (float) mean of the corners.
    """
    p = np.asarray(corners, dtype=np.float64)
    if p.shape != (4, 2):
        raise ValueError(f"a rectangle polygon has shape (4, 2), got {p.shape}")
    d01, d12 = p[1] - p[0], p[2] - p[1]
    angle = math.atan2(-d01[1], d01[0])
    angle = (angle + math.pi / 2) % math.pi - math.pi / 2
    cx, cy = p.mean(axis=0)
    return np.array([cx, cy, angle, np.hypot(*d01), np.hypot(*d12)])


def angle_difference(a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray | float:
    """Absolute grasp-angle difference modulo pi, in [0, pi/2] (a grasp is pi-symmetric)."""
    d = np.abs((np.asarray(a, dtype=np.float64) - b + math.pi / 2) % math.pi - math.pi / 2)
    return float(d) if d.ndim == 0 else d


def _polygon_area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _clip_convex(subject: np.ndarray, clip: np.ndarray) -> np.ndarray:
    """Sutherland–Hodgman: ``subject`` ∩ ``clip``, both convex and anticlockwise (signed area > 0)."""
    out = subject
    for i in range(len(clip)):
        if len(out) == 0:
            break
        a, b = clip[i], clip[(i + 1) % len(clip)]
        edge = b - a
        side = edge[0] * (out[:, 1] - a[1]) - edge[1] * (out[:, 0] - a[0])  # >= 0: inside
        kept = []
        for j in range(len(out)):
            p, q = out[j], out[(j + 1) % len(out)]
            sp, sq = side[j], side[(j + 1) % len(out)]
            if sp >= 0:
                kept.append(p)
            if (sp >= 0) != (sq >= 0):
                kept.append(p + (q - p) * (sp / (sp - sq)))
        out = np.asarray(kept).reshape(-1, 2)
    return out


def _anticlockwise(p: np.ndarray) -> np.ndarray:
    return p if _polygon_area(p) >= 0 else p[::-1]


def _polygon_iou(a: np.ndarray, b: np.ndarray) -> float:
    pa, pb = _anticlockwise(rectangle_to_polygon(a)), _anticlockwise(rectangle_to_polygon(b))
    area_a, area_b = _polygon_area(pa), _polygon_area(pb)
    inter = _clip_convex(pa, pb)
    inter_area = _polygon_area(inter) if len(inter) >= 3 else 0.0
    union = area_a + area_b - inter_area
    return inter_area / union if union > 0 else 0.0


def _pixel_mask(poly: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Integer points (xs, ys) inside (or on) the convex polygon ``poly``."""
    poly = _anticlockwise(poly)
    inside = np.ones(np.broadcast(xs, ys).shape, dtype=bool)
    for i in range(4):
        a, b = poly[i], poly[(i + 1) % 4]
        inside &= (b[0] - a[0]) * (ys - a[1]) - (b[1] - a[1]) * (xs - a[0]) >= -1e-9
    return inside


def _pixel_iou(a: np.ndarray, b: np.ndarray) -> float:
    pa, pb = rectangle_to_polygon(a), rectangle_to_polygon(b)
    both = np.concatenate([pa, pb])
    lo = np.maximum(np.floor(both.min(axis=0)), 0).astype(int)
    hi = np.maximum(np.ceil(both.max(axis=0)), 0).astype(int)
    xs = np.arange(lo[0], hi[0] + 1)[None, :]
    ys = np.arange(lo[1], hi[1] + 1)[:, None]
    ma, mb = _pixel_mask(pa, xs, ys), _pixel_mask(pb, xs, ys)
    union = np.count_nonzero(ma | mb)
    return np.count_nonzero(ma & mb) / union if union else 0.0


def rectangle_iou(a: RectangleLike, b: RectangleLike, method: IouMethod = "polygon") -> float:
    """IoU of two rotated rectangles (no angle gate): exact area (default) or official pixels."""
    ra, rb = as_rectangles(a), as_rectangles(b)
    if len(ra) != 1 or len(rb) != 1:
        raise ValueError(f"rectangle_iou compares two rectangles, got {len(ra)} and {len(rb)}")
    if method == "polygon":
        return _polygon_iou(ra[0], rb[0])
    if method == "pixel":
        return _pixel_iou(ra[0], rb[0])
    raise UnknownNameError("IoU method", method, IOU_METHODS)


def rectangle_match(
    pred: RectangleLike,
    gts: RectangleLike | Sequence[RectangleLike],
    iou_threshold: float = DEFAULT_IOU_THRESHOLD,
    angle_threshold: float = DEFAULT_ANGLE_THRESHOLD,
    method: IouMethod = "polygon",
) -> bool:
    """Whether ``pred`` matches ANY ground truth: angle error <= threshold and IoU > threshold."""
    p = as_rectangles(pred)
    if len(p) != 1:
        raise ValueError(f"rectangle_match takes one predicted rectangle, got {len(p)}")
    for gt in as_rectangles(gts):
        if angle_difference(p[0, 2], gt[2]) > angle_threshold + _ANGLE_EPS:
            continue
        if rectangle_iou(p[0], gt, method=method) > iou_threshold:
            return True
    return False


def evaluate_predictions(
    predictions: Sequence[RectangleLike | Sequence[RectangleLike] | None],
    ground_truths: Sequence[RectangleLike | Sequence[RectangleLike]],
    iou_threshold: float = DEFAULT_IOU_THRESHOLD,
    angle_threshold: float = DEFAULT_ANGLE_THRESHOLD,
    method: IouMethod = "polygon",
) -> float:
    """Accuracy = correct / total over samples.

    Each prediction is one rectangle, the top-n rectangles of a sample (a success if any one
    matches, as with GR-ConvNet's ``n_grasps``), or None / empty when the model found no grasp
    (a failure). ``ground_truths[i]`` holds all ground-truth rectangles of sample ``i``.
    """
    if len(predictions) != len(ground_truths):
        raise ValueError(
            f"got {len(predictions)} predictions for {len(ground_truths)} ground-truth samples"
        )
    if len(predictions) == 0:
        raise ValueError("evaluate_predictions needs at least one sample")
    correct = 0
    for pred, gts in zip(predictions, ground_truths, strict=True):
        candidates = as_rectangles(pred) if pred is not None else np.zeros((0, 5))
        if any(rectangle_match(c, gts, iou_threshold, angle_threshold, method) for c in candidates):
            correct += 1
    return correct / len(predictions)


def seen_unseen_h(seen_acc: float, unseen_acc: float) -> float:
    """Harmonic mean H of the seen and unseen accuracies (0 when both are 0)."""
    total = seen_acc + unseen_acc
    return 2.0 * seen_acc * unseen_acc / total if total > 0 else 0.0
