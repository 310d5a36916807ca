"""Rectangle metric: hand-computed cases and an independent check against shapely."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lgrasp_env.exceptions import UnknownNameError
from lgrasp_env.grasp import Grasp
from lgrasp_env.metrics import (
    angle_difference,
    evaluate_predictions,
    polygon_to_rectangle,
    rectangle_iou,
    rectangle_match,
    rectangle_to_polygon,
    seen_unseen_h,
)

shapely = pytest.importorskip("shapely")
from shapely.geometry import Polygon  # noqa: E402


def test_identical_rectangles_have_iou_one_and_match() -> None:
    rect = (120.0, 80.0, 0.4, 50.0, 20.0)
    assert rectangle_iou(rect, rect) == pytest.approx(1.0)
    assert rectangle_iou(rect, rect, method="pixel") == pytest.approx(1.0)
    assert rectangle_match(rect, [rect])


def test_grasp_objects_are_accepted() -> None:
    g = Grasp(100.0, 100.0, -0.3, 40.0, 20.0)
    assert rectangle_iou(g, g.to_action()) == pytest.approx(1.0)
    assert rectangle_match(g, [g, Grasp(10.0, 10.0, 0.0, 5.0, 5.0)])
    np.testing.assert_allclose(rectangle_to_polygon(g), g.corners())


def test_rotated_90_degrees_does_not_match_although_iou_is_high() -> None:
    a = (100.0, 100.0, 0.0, 40.0, 20.0)
    b = (100.0, 100.0, math.pi / 2, 40.0, 20.0)
    # The cross of two 40x20 rectangles: 20*20 / (800 + 800 - 400) = 1/3 > 0.25.
    assert rectangle_iou(a, b) == pytest.approx(1 / 3)
    assert not rectangle_match(b, [a])


def test_half_overlap_gives_one_third() -> None:
    a = (100.0, 100.0, 0.0, 40.0, 20.0)
    b = (120.0, 100.0, 0.0, 40.0, 20.0)
    assert rectangle_iou(a, b) == pytest.approx(1 / 3)
    assert rectangle_iou(a, b, method="pixel") == pytest.approx(1 / 3, abs=0.03)
    assert rectangle_match(b, [a])


def test_half_overlap_along_a_rotated_axis() -> None:
    a = np.array([100.0, 100.0, 0.7, 40.0, 20.0])
    # Shift by half the width along the closing axis (cos a, -sin a).
    b = a + [20 * math.cos(0.7), -20 * math.sin(0.7), 0, 0, 0]
    assert rectangle_iou(a, b) == pytest.approx(1 / 3)


def test_iou_threshold_is_strict() -> None:
    a = (100.0, 100.0, 0.0, 40.0, 20.0)
    b = (124.0, 100.0, 0.0, 40.0, 20.0)  # overlap 16 of union 64 -> exactly 0.25
    assert rectangle_iou(a, b) == pytest.approx(0.25, abs=1e-12)
    assert not rectangle_match(b, [a])
    assert rectangle_match((123.0, 100.0, 0.0, 40.0, 20.0), [a])


def test_angle_wraps_at_plus_minus_90_degrees() -> None:
    assert angle_difference(math.radians(89), math.radians(-89)) == pytest.approx(math.radians(2))
    assert angle_difference(math.pi / 2, -math.pi / 2) == pytest.approx(0.0, abs=1e-12)
    assert angle_difference(0.0, math.pi) == pytest.approx(0.0, abs=1e-12)
    assert angle_difference(0.0, math.pi / 2) == pytest.approx(math.pi / 2)
    a = (100.0, 100.0, math.radians(89), 40.0, 20.0)
    b = (100.0, 100.0, math.radians(-89), 40.0, 20.0)
    assert rectangle_match(a, [b])


def test_exactly_30_degrees_passes_and_31_fails() -> None:
    gt = (100.0, 100.0, 0.2, 40.0, 40.0)  # a square keeps the IoU high under rotation
    for sign in (1, -1):
        at_30 = (100.0, 100.0, 0.2 + sign * math.radians(30), 40.0, 40.0)
        at_31 = (100.0, 100.0, 0.2 + sign * math.radians(31), 40.0, 40.0)
        assert rectangle_iou(at_30, gt) > 0.6
        assert rectangle_match(at_30, [gt])
        assert not rectangle_match(at_31, [gt])


def test_match_against_any_ground_truth_and_none() -> None:
    pred = (50.0, 50.0, 0.0, 30.0, 10.0)
    far = (300.0, 300.0, 0.0, 30.0, 10.0)
    assert not rectangle_match(pred, [far])
    assert rectangle_match(pred, [far, pred])
    assert not rectangle_match(pred, [])


def test_polygon_round_trip() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        rect = np.array(
            [
                *rng.uniform(0, 400, 2),
                rng.uniform(-math.pi / 2, math.pi / 2),
                *rng.uniform(5, 80, 2),
            ]
        )
        np.testing.assert_allclose(
            polygon_to_rectangle(rectangle_to_polygon(rect)), rect, atol=1e-9
        )


def _shapely_iou(a: np.ndarray, b: np.ndarray) -> float:
    pa, pb = Polygon(rectangle_to_polygon(a)), Polygon(rectangle_to_polygon(b))
    return pa.intersection(pb).area / pa.union(pb).area


def test_polygon_iou_agrees_with_shapely_on_random_rectangles() -> None:
    rng = np.random.default_rng(1)
    overlapping = 0
    for _ in range(300):
        a = np.array([*rng.uniform(80, 120, 2), rng.uniform(-3, 3), *rng.uniform(5, 60, 2)])
        b = np.array([*rng.uniform(80, 120, 2), rng.uniform(-3, 3), *rng.uniform(5, 60, 2)])
        expected = _shapely_iou(a, b)
        overlapping += expected > 0
        assert rectangle_iou(a, b) == pytest.approx(expected, abs=1e-9)
    assert overlapping > 150  # the test exercises real intersections


def test_pixel_iou_is_close_to_shapely_for_large_rectangles() -> None:
    rng = np.random.default_rng(2)
    errors = []
    for _ in range(100):
        a = np.array([*rng.uniform(90, 110, 2), rng.uniform(-3, 3), *rng.uniform(30, 80, 2)])
        b = np.array([*rng.uniform(90, 110, 2), rng.uniform(-3, 3), *rng.uniform(30, 80, 2)])
        errors.append(abs(rectangle_iou(a, b, method="pixel") - _shapely_iou(a, b)))
    assert max(errors) < 0.04
    assert np.mean(errors) < 0.01


def test_pixel_iou_clips_negative_coordinates() -> None:
    # Half of each rectangle lies at x < 0; only the visible halves count.
    a = (0.0, 50.0, 0.0, 40.0, 20.0)
    b = (10.0, 50.0, 0.0, 40.0, 20.0)
    assert rectangle_iou(a, b, method="pixel") == pytest.approx(21 / 31, abs=0.02)
    assert rectangle_iou(a, b) == pytest.approx(30 / 50)


def test_unknown_method_lists_choices() -> None:
    with pytest.raises(UnknownNameError, match="pixel, polygon"):
        rectangle_iou((0, 0, 0, 1, 1), (0, 0, 0, 1, 1), method="raster")  # type: ignore[arg-type]


def test_evaluate_oracle_scores_one_and_random_near_zero() -> None:
    rng = np.random.default_rng(3)
    gts = [
        [np.array([*rng.uniform(50, 370, 2), rng.uniform(-1.5, 1.5), 40.0, 20.0]) for _ in range(3)]
        for _ in range(200)
    ]
    assert evaluate_predictions([g[1] for g in gts], gts) == 1.0
    random_preds = [
        np.array([*rng.uniform(0, 416, 2), rng.uniform(-1.5, 1.5), 40.0, 20.0]) for _ in gts
    ]
    assert evaluate_predictions(random_preds, gts) < 0.05
    # None (no grasp found) is a failure; top-n counts if any matches.
    assert evaluate_predictions([None, [random_preds[1], gts[1][0]]], gts[:2]) == 0.5


def test_evaluate_rejects_mismatched_lengths() -> None:
    with pytest.raises(ValueError, match="2 predictions for 1"):
        evaluate_predictions([None, None], [[(0, 0, 0, 1, 1)]])


def test_seen_unseen_harmonic_mean() -> None:
    assert seen_unseen_h(0.5, 0.25) == pytest.approx(1 / 3)
    assert seen_unseen_h(0.8, 0.8) == pytest.approx(0.8)
    assert seen_unseen_h(0.0, 0.0) == 0.0
