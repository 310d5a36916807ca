"""The built-in ``primitives`` object set: coloured blocks, cylinders, balls and capsules.

Generated in code (no download), with analytic antipodal grasps. Names read
"<size> <colour> <shape>" (e.g. "small red block"); the category is the shape.
"""

from __future__ import annotations

import itertools
import math

from lgrasp_env.objects.object_model import (
    CollisionGeom,
    GraspLabel,
    ObjectModel,
    RestingPose,
    VisualSpec,
)
from lgrasp_env.objects.object_set import ObjectSet

COLORS: dict[str, tuple[float, float, float]] = {
    "red": (0.80, 0.12, 0.10),
    "green": (0.15, 0.62, 0.20),
    "blue": (0.12, 0.30, 0.80),
    "yellow": (0.92, 0.80, 0.10),
    "orange": (0.95, 0.48, 0.08),
    "purple": (0.50, 0.20, 0.65),
}
SIZES = ("small", "large")
SHAPES = ("block", "cylinder", "ball", "capsule")
SYNONYMS = {
    "block": ("cube", "box"),
    "cylinder": ("can", "tube"),
    "ball": ("sphere",),
    "capsule": ("pill",),
}
DENSITY = 400.0  # kg/m^3: light wood / plastic, so every primitive is liftable
JAW_HEIGHT = 0.022  # 2F-85 pad width
_QUARTER_TURN = math.sqrt(0.5)


def _block(half: float) -> tuple[tuple[CollisionGeom, ...], tuple[RestingPose, ...]]:
    geom = CollisionGeom("box", (half, half, half))
    grasps = []
    for axis in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)):
        across = 1 if axis[0] else 0  # the face-parallel horizontal axis
        for offset in (-0.4, 0.0, 0.4):
            center = [0.0, 0.0, 0.0]
            center[across] = offset * (half - JAW_HEIGHT / 2)
            grasps.append(GraspLabel(tuple(center), axis, 2 * half, JAW_HEIGHT))
    return (geom,), (RestingPose((1.0, 0.0, 0.0, 0.0), half, 1.0, tuple(grasps)),)


def _radial_grasps(radius: float, count: int = 6) -> tuple[GraspLabel, ...]:
    """Grasps through the vertical axis, every 180/count degrees."""
    return tuple(
        GraspLabel(
            (0.0, 0.0, 0.0),
            (math.cos(math.pi * k / count), math.sin(math.pi * k / count), 0.0),
            2 * radius,
            JAW_HEIGHT,
        )
        for k in range(count)
    )


def _cylinder(radius: float, half_height: float):
    geom = CollisionGeom("cylinder", (radius, half_height))
    pose = RestingPose((1.0, 0.0, 0.0, 0.0), half_height, 1.0, _radial_grasps(radius))
    return (geom,), (pose,)


def _ball(radius: float):
    geom = CollisionGeom("sphere", (radius,))
    pose = RestingPose((1.0, 0.0, 0.0, 0.0), radius, 1.0, _radial_grasps(radius))
    return (geom,), (pose,)


def _capsule(radius: float, half_length: float):
    geom = CollisionGeom("capsule", (radius, half_length))
    # Lying down: object z (the capsule axis) along world x; closing across it (object y).
    grasps = tuple(
        GraspLabel((0.0, 0.0, t * half_length), (0.0, 1.0, 0.0), 2 * radius, JAW_HEIGHT)
        for t in (-0.6, -0.3, 0.0, 0.3, 0.6)
    )
    pose = RestingPose((_QUARTER_TURN, 0.0, _QUARTER_TURN, 0.0), radius, 1.0, grasps)
    return (geom,), (pose,)


def _shape_geometry(shape: str, size: str):
    large = size == "large"
    if shape == "block":
        return _block(0.03 if large else 0.022)
    if shape == "cylinder":
        return _cylinder(0.03 if large else 0.022, 0.05 if large else 0.035)
    if shape == "ball":
        return _ball(0.032 if large else 0.024)
    return _capsule(0.024 if large else 0.018, 0.045 if large else 0.03)


def _extent(geoms: tuple[CollisionGeom, ...]) -> tuple[float, float, float]:
    g = geoms[0]
    if g.type == "box":
        return tuple(2 * s for s in g.size)  # type: ignore[return-value]
    if g.type == "cylinder":
        return (2 * g.size[0], 2 * g.size[0], 2 * g.size[1])
    if g.type == "sphere":
        return (2 * g.size[0],) * 3  # type: ignore[return-value]
    return (2 * g.size[0], 2 * g.size[0], 2 * (g.size[0] + g.size[1]))


def is_seen_primitive(shape: str, color: str) -> bool:
    """Fixed split: one in three (shape, colour) combinations is held out as unseen."""
    return (SHAPES.index(shape) + list(COLORS).index(color)) % 3 != 0


def make_primitive_set() -> ObjectSet:
    """All sizes × colours × shapes (48 objects); about a third unseen."""
    objects = []
    seen = set()
    for shape, color, size in itertools.product(SHAPES, COLORS, SIZES):
        geoms, poses = _shape_geometry(shape, size)
        volume = sum(g.geom_volume() for g in geoms)
        object_id = f"{size}_{color}_{shape}"
        objects.append(
            ObjectModel(
                id=object_id,
                name=f"{size} {color} {shape}",
                category=shape,
                colors=(color,),
                collision=geoms,
                resting_poses=poses,
                mass=DENSITY * volume,
                visual=VisualSpec(rgba=(*COLORS[color], 1.0)),
                synonyms=tuple(f"{size} {color} {s}" for s in SYNONYMS[shape]),
                friction=(1.0, 0.02, 0.002) if shape == "ball" else (1.0, 0.02, 0.0001),
                condim=6 if shape == "ball" else 4,
                extent=_extent(geoms),
                source="generated by lgrasp_env (primitives)",
            )
        )
        if is_seen_primitive(shape, color):
            seen.add(object_id)
    return ObjectSet("primitives", tuple(objects), frozenset(seen))
