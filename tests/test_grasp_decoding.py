"""Map decoding: planted peaks come back at the right place, angle and width, ranked."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from lgrasp_env.metrics.rectangle_metric import rectangle_match
from policies.models import GraspMaps
from policies.models.grasp_decoding import (
    DecodeConfig,
    decode_batch,
    decode_grasps,
    find_peaks,
    grasp_to_rectangle,
    region_centre,
)

SIZE = 224


def _maps(peaks: list[tuple[int, int, float, float, float]]):
    """(pos, cos, sin, width) with a gaussian quality blob per (row, col, height, angle, w)."""
    rows, cols = np.mgrid[:SIZE, :SIZE]
    pos = np.zeros((SIZE, SIZE))
    angle = np.zeros((SIZE, SIZE))
    width = np.zeros((SIZE, SIZE))
    for r, c, height, a, w in peaks:
        blob = height * np.exp(-((rows - r) ** 2 + (cols - c) ** 2) / (2 * 6.0**2))
        near = blob > 0.05
        pos = np.maximum(pos, blob)
        angle[near], width[near] = a, w
    return pos, np.cos(2 * angle), np.sin(2 * angle), width


def test_planted_peak_decodes_to_its_rectangle():
    pos, cos, sin, width = _maps([(80, 150, 1.0, 0.5, 60 / 150)])
    (grasp,) = decode_grasps(pos, cos, sin, width)
    assert (grasp.x, grasp.y) == (150.5, 80.5)  # pixel (80, 150) centre, continuous coords
    assert grasp.angle == pytest.approx(0.5, abs=1e-6)
    assert grasp.width == pytest.approx(60.0, abs=1e-6)
    assert grasp.height == pytest.approx(30.0, abs=1e-6)
    grasp.validate(SIZE, SIZE)
    truth = (150.0, 80.0, 0.5 + math.pi, 60.0, 30.0)  # the angle is only defined mod pi
    assert rectangle_match(grasp_to_rectangle(grasp), [truth])


def test_angles_wrap_to_half_pi_and_width_scale_is_configurable():
    pos, cos, sin, width = _maps([(100, 100, 1.0, -1.2, 0.5)])
    (grasp,) = decode_grasps(pos, cos, sin, width, config=DecodeConfig(width_scale=112.0))
    assert grasp.angle == pytest.approx(-1.2, abs=1e-6)
    assert grasp.width == pytest.approx(56.0, abs=1e-6)
    assert -math.pi / 2 <= grasp.angle < math.pi / 2


def test_ranking_spacing_and_threshold():
    pos, cos, sin, width = _maps(
        [(60, 60, 0.6, 0.0, 0.2), (150, 160, 0.9, 1.0, 0.3), (70, 68, 0.5, 0.0, 0.2)]
    )
    grasps = decode_grasps(pos, cos, sin, width, num_grasps=5)
    # The third blob sits 8 px from the first: within min_distance, so suppressed.
    assert [(g.y, g.x) for g in grasps] == [(150.5, 160.5), (60.5, 60.5)]
    assert grasps[0].angle == pytest.approx(1.0, abs=1e-6)
    assert len(decode_grasps(pos, cos, sin, width, num_grasps=1)) == 1
    assert decode_grasps(pos * 0.1, cos, sin, width) == []  # nothing above 0.2


def test_border_and_fallback():
    pos, cos, sin, width = _maps([(5, 100, 1.0, 0.0, 0.3)])
    assert decode_grasps(pos, cos, sin, width) == []  # inside the excluded 20-px border
    near_edge = decode_grasps(pos, cos, sin, width, config=DecodeConfig(exclude_border=0))
    assert (near_edge[0].y, near_edge[0].x) == (5.5, 100.5)
    weak = decode_grasps(pos * 0.1, cos, sin, width, config=DecodeConfig(fallback_to_argmax=True))
    assert len(weak) == 1 and (weak[0].y, weak[0].x) == (5.5, 100.5)


def test_find_peaks_plateau_gives_one_peak():
    q = np.zeros((64, 64))
    q[30:33, 30:33] = 1.0
    peaks = find_peaks(q, min_distance=5, threshold_abs=0.2, num_peaks=10)
    assert peaks.shape == (1, 2) and tuple(peaks[0]) == (30, 30)


def test_decode_batch_takes_torch_maps():
    first = _maps([(80, 150, 1.0, 0.5, 0.4)])
    second = _maps([(120, 40, 1.0, -0.3, 0.2)])
    maps = GraspMaps(
        *(
            torch.from_numpy(np.stack([a, b])[:, None]).float()
            for a, b in zip(first, second, strict=True)
        )
    )
    out = decode_batch(maps, num_grasps=3)
    assert [len(g) for g in out] == [1, 1]
    assert (out[1][0].x, out[1][0].y) == (40.5, 120.5)
    assert out[1][0].angle == pytest.approx(-0.3, abs=1e-5)
    assert out[1][0].width == pytest.approx(30.0, abs=1e-4)


@pytest.mark.parametrize("angle", [-1.4, -0.6, 0.0, 0.4, 1.2])
def test_decoding_the_datasets_targets_recovers_its_rectangle(angle):
    """Loader targets and decoder agree on position, angle and width conventions."""
    from policies.data import draw_grasp_targets

    truth = np.array([[120.3, 90.7, angle, 50.0, 20.0]])
    t = draw_grasp_targets(truth, SIZE)
    (grasp,) = decode_grasps(t["pos"], t["cos"], t["sin"], t["width"], config=DecodeConfig(112.0))
    assert rectangle_match(grasp_to_rectangle(grasp), truth)
    assert abs(grasp.x - 120.3) < 1.5 and abs(grasp.y - 90.7) < 1.5
    assert grasp.width == pytest.approx(50.0, rel=0.05)


def test_decoding_scales_with_the_map_size():
    at_224 = DecodeConfig.for_image_size(224)
    assert at_224 == DecodeConfig(width_scale=112.0)  # GR-ConvNet's constants at 224
    at_128 = DecodeConfig.for_image_size(128, width_scale=100.0)
    assert at_128.width_scale == 100.0 and at_128.min_distance == 11
    assert at_128.q_sigma == pytest.approx(2.0 * 128 / 224)
    # A peak 15 px from the border of a 128 map is found; the 224 border of 20 px hides it.
    size = 128
    rows, cols = np.mgrid[:size, :size]
    pos = np.exp(-((rows - 15) ** 2 + (cols - 64) ** 2) / (2 * 3.0**2))
    one = np.ones((size, size))
    (grasp,) = decode_grasps(pos, one, 0 * one, 0.2 * one, config=at_128)
    assert (grasp.x, grasp.y, grasp.width) == pytest.approx((64.5, 15.5, 20.0))
    assert decode_grasps(pos, one, 0 * one, 0.2 * one, config=DecodeConfig()) == []
    with pytest.raises(ValueError, match="image size"):
        DecodeConfig.for_image_size(0)


def _bar(quality_at_left: float):
    """A horizontal bar of good grasps (rows 100-110, cols 60-160) whose quality rises
    slightly to the left end, as on a bottle lying down; widths differ along it."""
    pos = np.zeros((SIZE, SIZE))
    cols = np.arange(60, 161)
    pos[100:111, 60:161] = 0.9 + (quality_at_left - 0.9) * (160 - cols) / 100
    width = np.zeros((SIZE, SIZE))
    width[100:111, 60:161] = np.where(cols < 110, 0.2, 0.3)
    return pos, np.ones((SIZE, SIZE)), np.zeros((SIZE, SIZE)), width


def test_region_centre_reads_the_middle_of_the_good_grasps_not_the_peak():
    pos, cos, sin, width = _bar(quality_at_left=1.0)
    cfg = DecodeConfig(q_sigma=0.5, angle_sigma=0.5, width_sigma=0.5, min_distance=5)
    (at_peak,) = decode_grasps(pos, cos, sin, width, 1, cfg)
    (centred,) = decode_grasps(
        pos, cos, sin, width, 1, DecodeConfig(**{**vars(cfg), "centre": "region"})
    )
    assert at_peak.x < 70  # the best-scored end of the bar
    assert abs(centred.x - 110.5) <= 1.0 and abs(centred.y - 105.5) <= 1.0
    assert centred.width == pytest.approx(0.3 * cfg.width_scale, rel=0.05)  # read there
    # A stricter region (only the top 2 % of the peak) stays near the peak's end.
    strict = DecodeConfig(**{**vars(cfg), "centre": "region", "region_fraction": 0.98})
    (near,) = decode_grasps(pos, cos, sin, width, 1, strict)
    assert at_peak.x <= near.x < 80


def test_region_centre_stays_inside_a_non_convex_region():
    q = np.zeros((50, 50))
    q[5:45, 5:10] = 1.0  # an L: its centroid lies outside it
    q[40:45, 5:45] = 1.0
    row, col = region_centre(q, 6, 6, 0.8)
    assert q[row, col] == 1.0


@pytest.mark.parametrize(
    "kwargs, match",
    [({"centre": "middle"}, r"centre must be one of \('peak', 'region'\)"),
     ({"region_fraction": 0.0}, r"region_fraction must be in \(0, 1\]"),
     ({"region_fraction": 1.5}, r"region_fraction must be in \(0, 1\]")],
)  # fmt: skip
def test_bad_decode_settings_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DecodeConfig(**kwargs)


def test_the_best_pixel_fallback_is_read_at_the_pixel_even_with_region_centres():
    q = np.full((64, 64), 0.05)
    q[40, 50] += 0.01  # below the threshold: no peak, only the fallback
    ones = np.ones_like(q)
    cfg = DecodeConfig(centre="region", fallback_to_argmax=True, min_distance=5)
    (best,) = decode_grasps(q, ones, 0 * ones, ones / 10, 1, cfg)
    assert (best.x, best.y) == (50.5, 40.5)  # not the flat map's centre


def test_two_peaks_of_one_region_give_one_grasp():
    # Two bumps on one plateau: two peaks at the peak reading, one region at the region one.
    q = np.zeros((96, 96))
    q[40:56, 10:86] = 0.85
    q[48, 20] = q[48, 75] = 1.0
    ones = np.ones_like(q)
    cfg = DecodeConfig(q_sigma=0.5, angle_sigma=0.5, width_sigma=0.5, min_distance=5)
    peaks = decode_grasps(q, ones, 0 * ones, ones / 10, 2, cfg)
    assert sorted(round(g.x) for g in peaks) == [20, 76]  # the two bumps
    region = decode_grasps(
        q, ones, 0 * ones, ones / 10, 2, DecodeConfig(**{**vars(cfg), "centre": "region"})
    )
    assert len(region) == 1 and abs(region[0].x - 48.0) <= 1.0
