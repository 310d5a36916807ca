"""Packed layouts: convex table footprints, their separating-axis tests, and the env's
``layout="packed"`` scenes (footprints apart, objects at rest, deterministic)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from lgrasp_env.envs.episode_builder import SETTLE_SPEED, _object_speed
from lgrasp_env.exceptions import UnknownNameError
from lgrasp_env.objects.object_model import CollisionGeom, ObjectModel, RestingPose
from lgrasp_env.scene.object_footprint import (
    FootprintCollider,
    convex_hull_2d,
    edge_normals,
    footprint,
    polygons_overlap,
    rotate_2d,
)

shapely = pytest.importorskip("shapely")
from shapely.geometry import Polygon  # noqa: E402


def _box(id_: str, half: tuple[float, float, float]) -> ObjectModel:
    pose = RestingPose((1.0, 0.0, 0.0, 0.0), half[2])
    return ObjectModel(id_, id_, "box", ("red",), (CollisionGeom("box", half),), (pose,), 0.1)


def test_box_footprint_is_its_rectangle_and_turns_with_the_pose() -> None:
    box = _box("b", (0.10, 0.02, 0.03))
    hull = footprint(box, 0)
    assert Polygon(hull).area == pytest.approx(0.2 * 0.04)
    tipped = ObjectModel(
        "t",
        "t",
        "box",
        ("red",),
        box.collision,
        (RestingPose((math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0), 0.02),),
        0.1,
    )  # stood on its long side: the footprint becomes 0.2 x 0.06
    assert Polygon(footprint(tipped, 0)).area == pytest.approx(0.2 * 0.06)


def test_round_footprints_enclose_their_shapes() -> None:
    for geom in (CollisionGeom("cylinder", (0.03, 0.05)), CollisionGeom("sphere", (0.04,))):
        obj = ObjectModel(
            "r", "r", "can", ("red",), (geom,), (RestingPose((1, 0, 0, 0), 0.05),), 0.1
        )
        hull = Polygon(footprint(obj, 0))
        radius = geom.size[0]
        assert hull.contains(shapely.geometry.Point(0, 0).buffer(radius * 0.999, 64))
        assert hull.area < math.pi * radius**2 * 1.06  # tight, not a bounding square


def test_convex_hull_and_normals() -> None:
    rng = np.random.default_rng(0)
    points = rng.normal(size=(200, 2))
    hull = convex_hull_2d(points)
    assert Polygon(hull).is_valid and Polygon(hull).exterior.is_ccw
    assert Polygon(hull).area == pytest.approx(Polygon(points).convex_hull.area)
    normals = edge_normals(hull)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)
    # Outward: the centroid lies behind every edge.
    centroid = hull.mean(axis=0)
    assert np.all(np.einsum("ij,ij->i", normals, centroid - hull) < 0)


def test_overlap_tests_agree_with_shapely() -> None:
    rng = np.random.default_rng(1)
    for _ in range(300):
        a = convex_hull_2d(rng.normal(size=(8, 2)) * rng.uniform(0.2, 1.0))
        b = convex_hull_2d(rng.normal(size=(8, 2)) * rng.uniform(0.2, 1.0))
        offset = rng.uniform(-2.5, 2.5, size=2)
        expected = Polygon(a).intersects(Polygon(b + offset))
        assert polygons_overlap(a, b + offset) == expected
        collider = FootprintCollider(a - offset, [(b, edge_normals(b))], 0.0)
        assert collider.hits(np.zeros(2)) == expected
        assert collider.hits_one(np.zeros(2), 0) == expected
        # With a gap, clear shapes closer than it count as touching (conservatively).
        distance = Polygon(a).distance(Polygon(b + offset))
        if distance > 0.05:
            assert not polygons_overlap(a, b + offset, gap=0.04)
        if 0 < distance < 0.02:
            assert polygons_overlap(a, b + offset, gap=0.02)
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert not polygons_overlap(square, rotate_2d(square, 0.3) + (3, 0))


def test_point_speed_counts_rocking_in_place_as_rest() -> None:
    class Inst:
        qvel_address = 0
        model = _box("b", (0.03, 0.03, 0.03))

    class Data:
        qvel = np.array([0.0, 0.0, 0.0, 0.01, 0.0, 0.0])  # 0.01 rad/s: corners at 0.5 mm/s

    assert _object_speed(Data, Inst, point_speed=False) >= SETTLE_SPEED
    assert _object_speed(Data, Inst, point_speed=True) < SETTLE_SPEED
    Data.qvel = np.array([0.003, 0.0, 0.0, 0.0, 0.0, 0.0])  # sliding: moving either way
    assert _object_speed(Data, Inst, point_speed=True) >= SETTLE_SPEED


@pytest.fixture(scope="module")
def packed_env():
    env = gym.make("LangGrasp-Cluttered-v0", layout="packed")
    yield env
    env.close()


def test_packed_scenes_keep_footprints_apart_and_are_deterministic(packed_env) -> None:
    env = packed_env.unwrapped
    cx, cy = env.arena.workspace_center
    hx, hy = env.arena.workspace_half_size
    counts = []
    for seed in range(6):
        obs, info = packed_env.reset(seed=seed)
        counts.append(len(info["objects"]))
        polygons = [Polygon(p.footprint) for p in env.placements]
        for i, a in enumerate(polygons):
            lo_x, lo_y, hi_x, hi_y = a.bounds
            assert cx - hx - 1e-9 <= lo_x and hi_x <= cx + hx + 1e-9
            assert cy - hy - 1e-9 <= lo_y and hi_y <= cy + hy + 1e-9
            for b in polygons[i + 1 :]:
                assert not a.intersects(b)
        again, info_again = packed_env.reset(seed=seed)
        np.testing.assert_array_equal(obs["rgb"], again["rgb"])
        assert info["instruction"] == info_again["instruction"]
    assert min(counts) >= 4


def test_unknown_layout_is_named() -> None:
    with pytest.raises(UnknownNameError, match="layout.*packed.*sparse"):
        gym.make("LangGrasp-Single-v0", layout="tight")
