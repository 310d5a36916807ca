"""Household-like shapes from a handful of drawn dimensions: bottles, jars, cans, cups, boxes,
cartons, mugs (with handles), bowls, tools (handle + head) and fruit.

``draw_shape(rng)`` draws a ``ShapeParams`` (cheap: a few numbers); ``shape_geometry``
turns it into a visual mesh and convex hulls. Ranges are chosen so every shape has a part
the 2F-85 can close on that is at most 70 mm across (its 85 mm stroke minus side gaps) and
at least 29 mm above the table (the fingertips reach ~25 mm below the TCP). Open vessels
(cups, mugs, bowls) are taken across their wall (``rim_grasps``), which is made 6-7 mm
thick so the env's depth-based lift sees the rim between the jaws (thinner rims let it
see the floor inside, and the TCP went down until the fingers' linkage hit the rim).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lgrasp_env.objects.procedural.lathe_geometry import (
    CrossSection,
    Hull,
    MeshPart,
    hollow_lathe,
    solid_lathe,
    tube,
)

# Category → relative frequency in a pool.
CATEGORY_WEIGHTS: dict[str, float] = {
    "bottle": 1.0,
    "jar": 1.0,
    "can": 1.0,
    "cup": 0.8,
    "box": 1.2,
    "carton": 0.8,
    "mug": 1.0,
    "bowl": 0.7,
    "tool": 0.8,
    "fruit": 1.0,
}
CATEGORIES = tuple(CATEGORY_WEIGHTS)
TOOL_KINDS = ("hammer", "mallet", "brush")
FRUIT_KINDS = ("apple", "orange", "lemon", "plum", "lime", "peach")
WALL = {"cup": 0.0065, "mug": 0.007, "bowl": 0.006}  # vessel wall thickness (m)


@dataclass(frozen=True)
class ShapeParams:
    """A category, the noun a person would use, and the drawn dimensions (m)."""

    category: str
    noun: str
    dims: tuple[tuple[str, float], ...]
    size_quantile: float  # where the object's main size lies in its category's range (0..1)

    def __getitem__(self, key: str) -> float:
        return dict(self.dims)[key]


def _uniform(rng: np.random.Generator, low: float, high: float, quantiles: list[float]) -> float:
    q = float(rng.random())
    quantiles.append(q)
    return low + q * (high - low)


def draw_shape(rng: np.random.Generator, category: str | None = None) -> ShapeParams:
    """Draw a category (unless given) and its dimensions from ``rng``."""
    if category is None:
        weights = np.array(list(CATEGORY_WEIGHTS.values()))
        category = CATEGORIES[int(rng.choice(len(CATEGORIES), p=weights / weights.sum()))]
    q: list[float] = []
    u = lambda low, high: _uniform(rng, low, high, q)  # noqa: E731
    noun = category
    if category == "bottle":
        dims = dict(
            radius=u(0.026, 0.034),
            body=u(0.08, 0.12),
            shoulder=u(0.02, 0.035),
            neck_radius=u(0.0135, 0.018),
            neck=u(0.03, 0.045),
            squareness=rng.choice([2.0, 2.0, 4.0]),
        )
    elif category == "jar":
        dims = dict(
            radius=u(0.027, 0.034),
            height=u(0.07, 0.11),
            lid=u(0.012, 0.02),
            squareness=rng.choice([2.0, 3.0]),
        )
    elif category == "can":
        dims = dict(radius=u(0.026, 0.034), height=u(0.07, 0.12))
    elif category == "cup":
        dims = dict(radius=u(0.029, 0.035), taper=u(0.7, 0.9), height=u(0.07, 0.10))
    elif category == "box":
        dims = dict(
            half_x=u(0.02, 0.033),
            half_y=u(0.032, 0.06),
            height=u(0.05, 0.11),
            squareness=u(6.0, 10.0),
        )
    elif category == "carton":
        dims = dict(
            half_x=u(0.025, 0.033),
            half_y=u(0.025, 0.04),
            height=u(0.12, 0.17),
            squareness=u(7.0, 12.0),
        )
    elif category == "mug":
        dims = dict(radius=u(0.029, 0.035), height=u(0.07, 0.095), handle=u(0.018, 0.026))
    elif category == "bowl":
        dims = dict(radius=u(0.032, 0.038), height=u(0.05, 0.062), foot=u(0.5, 0.65))
    elif category == "tool":
        noun = TOOL_KINDS[int(rng.integers(len(TOOL_KINDS)))]
        dims = dict(
            head_x=u(0.015, 0.022),
            head_y=u(0.024, 0.034),
            head_z=u(0.05, 0.065),
            handle_radius=u(0.011, 0.015),
            handle=u(0.08, 0.13),
        )
    elif category == "fruit":
        noun = FRUIT_KINDS[int(rng.integers(len(FRUIT_KINDS)))]
        dims = dict(radius=u(0.029, 0.034), height=u(0.058, 0.068), oval=u(0.9, 1.0))
    else:
        raise ValueError(f"category must be one of {CATEGORIES}, got {category!r}")
    quantile = float(np.mean(q[:3]))
    return ShapeParams(category, noun, tuple((k, float(v)) for k, v in dims.items()), quantile)


def shape_geometry(shape: ShapeParams) -> tuple[MeshPart, list[Hull]]:
    """Visual mesh and convex hull point sets of ``shape`` (object resting on z = 0)."""
    p, c = shape, shape.category
    if c == "bottle":
        r, body, shoulder, neck = p["radius"], p["body"], p["shoulder"], p["neck"]
        k = p["neck_radius"] / r
        t = np.linspace(0.0, 1.0, 5)[1:]
        z = [0.0, 0.004, body] + list(body + shoulder * t) + [body + shoulder + neck]
        s = [0.95, 1.0, 1.0] + list(k + (1 - k) * np.cos(t * np.pi / 2)) + [k]
        return solid_lathe(CrossSection(r, r, p["squareness"]), z, s)
    if c == "jar":
        r, h, lid = p["radius"], p["height"], p["lid"]
        z = [0.0, 0.004, h - lid - 0.003, h - lid, h - 0.002, h]
        s = [0.95, 1.0, 1.0, 0.97, 0.97, 0.94]
        return solid_lathe(CrossSection(r, r, p["squareness"]), z, s)
    if c == "can":
        r, h = p["radius"], p["height"]
        return solid_lathe(CrossSection(r, r), [0.0, 0.004, h - 0.004, h], [0.92, 1.0, 1.0, 0.94])
    if c in ("box", "carton"):
        section = CrossSection(p["half_x"], p["half_y"], p["squareness"])
        h = p["height"]
        return solid_lathe(section, [0.0, 0.003, h - 0.003, h], [0.96, 1.0, 1.0, 0.96], n=64)
    if c == "cup":
        r, h = p["radius"], p["height"]
        return hollow_lathe(
            CrossSection(r, r), [0.0, h], [p["taper"], 1.0], wall=WALL["cup"], base=0.006
        )
    if c == "bowl":
        r, h, foot = p["radius"], p["height"], p["foot"]
        z = [0.0, 0.3 * h, 0.65 * h, h]
        s = [foot, foot + 0.55 * (1 - foot), foot + 0.85 * (1 - foot), 1.0]
        return hollow_lathe(CrossSection(r, r), z, s, wall=WALL["bowl"], base=0.006)
    if c == "mug":
        return _mug(p["radius"], p["height"], p["handle"])
    if c == "tool":
        return _tool(p)
    if c == "fruit":
        return _fruit(p["radius"], p["height"], p["oval"])
    raise ValueError(f"unknown category {c!r}")


def _mug(radius: float, height: float, reach: float) -> tuple[MeshPart, list[Hull]]:
    body, hulls = hollow_lathe(
        CrossSection(radius, radius), [0.0, height], [1.0, 1.0], WALL["mug"], 0.006
    )
    angle = np.linspace(-np.pi / 2, np.pi / 2, 7)
    mid, half = 0.52 * height, 0.3 * height
    points = np.column_stack(
        [radius - 0.004 + reach * np.cos(angle), np.zeros_like(angle), mid + half * np.sin(angle)]
    )
    handle, handle_hulls = tube(points, 0.0055)
    return MeshPart.concatenate([body, handle]), hulls + handle_hulls


def _tool(p: ShapeParams) -> tuple[MeshPart, list[Hull]]:
    """A head standing on the table with a handle lying along +x from its side."""
    squareness = {"hammer": 8.0, "mallet": 2.0, "brush": 10.0}[p.noun]
    head, head_hulls = solid_lathe(
        CrossSection(p["head_x"], p["head_y"], squareness),
        [0.0, 0.003, p["head_z"] - 0.003, p["head_z"]],
        [0.96, 1.0, 1.0, 0.96],
        n=48,
    )
    r, length = p["handle_radius"], p["handle"]
    handle, handle_hulls = solid_lathe(CrossSection(r, r), [0.0, length], [1.0, 0.85], n=24)
    # Lathe axis z → world +x, starting inside the head, resting on the table.
    rotation = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    offset = np.array([p["head_x"] * 0.5, 0.0, r])
    handle = handle.transformed(rotation, offset)
    handle_hulls = [h @ rotation.T + offset for h in handle_hulls]
    return MeshPart.concatenate([head, handle]), head_hulls + handle_hulls


def _fruit(radius: float, height: float, oval: float) -> tuple[MeshPart, list[Hull]]:
    """An oblate blob with a flattened bottom (so it rests on it) and a dimple-free top."""
    polar = np.radians(np.linspace(155.0, 15.0, 9))
    half_h = height / (np.cos(polar[-1]) - np.cos(polar[0]))
    z = (np.cos(polar) - np.cos(polar[0])) * half_h
    s = np.sin(polar) / np.sin(polar).max()
    return solid_lathe(CrossSection(radius, radius * oval), z, s)


def nominal_extent(shape: ShapeParams) -> tuple[float, float, float]:
    """Bounding-box size (m) from the dimensions alone, without building the geometry."""
    p, c = shape, shape.category
    if c == "bottle":
        return (2 * p["radius"], 2 * p["radius"], p["body"] + p["shoulder"] + p["neck"])
    if c in ("box", "carton"):
        return (2 * p["half_x"], 2 * p["half_y"], p["height"])
    if c == "mug":
        return (2 * p["radius"] + p["handle"], 2 * p["radius"], p["height"])
    if c == "tool":
        return (p["head_x"] * 1.5 + p["handle"], 2 * p["head_y"], p["head_z"])
    radius = p["radius"]
    return (2 * radius, 2 * radius, p["height"])


def nominal_volume(shape: ShapeParams) -> float:
    """Volume (m^3) the mass is drawn for: solid shapes by their bounding extent × a fill
    factor; vessels by their walls (a pure function of the dimensions, so the unbuilt and the
    built object weigh the same)."""
    x, y, z = nominal_extent(shape)
    fill = {
        "bottle": 0.55,
        "jar": 0.75,
        "can": 0.78,
        "box": 0.95,
        "carton": 0.95,
        "tool": 0.45,
        "fruit": 0.5,
        "cup": 0.2,
        "mug": 0.22,
        "bowl": 0.18,
    }[shape.category]
    return fill * x * y * z


def design_grasp(
    shape: ShapeParams,
) -> tuple[tuple[float, float, float], tuple[float, float, float], float]:
    """The grasp the dimensions were drawn for: (centre, closing axis, opening), in the
    resting frame before centring (z up from the table)."""
    p, c = shape, shape.category
    if c == "bottle":
        top = p["body"] + p["shoulder"] + p["neck"]
        return (0.0, 0.0, top - 0.02), (0.0, 1.0, 0.0), 2 * p["neck_radius"]
    if c in ("box", "carton"):
        return (0.0, 0.0, p["height"] - 0.02), (1.0, 0.0, 0.0), 2 * p["half_x"]
    if c == "tool":
        return (0.0, 0.0, p["head_z"] - 0.02), (1.0, 0.0, 0.0), 2 * p["head_x"]
    if c in VESSELS:
        centre, axis, opening = rim_grasps(shape, count=1)[0]
        return tuple(float(v) for v in centre), tuple(float(v) for v in axis), float(opening)
    _, width, height = nominal_extent(shape)
    return (0.0, 0.0, height - 0.02), (0.0, 1.0, 0.0), width


VESSELS = ("cup", "mug", "bowl")


def rim_grasps(shape: ShapeParams, count: int = 6) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Grasps across the wall of an open vessel, (centre, radial axis, opening), in the
    resting frame before centring. A top-down gripper cannot take a cup across its body: the
    region between the jaws is the cup's inside, so the TCP would go down to the floor and
    the palm would land on the rim. The TCP height follows the env's rule for the rim seen
    between the jaws (half the height, at most 35 mm below it)."""
    if shape.category not in VESSELS:
        return []
    wall = WALL[shape.category]
    height, radius = shape["height"], shape["radius"]
    tcp = height - min(height / 2, 0.035)
    grasps = []
    for k in range(count):
        angle = np.pi * (2 * k + 1) / count  # never 0: the mug's handle is on +x
        axis = np.array([np.cos(angle), np.sin(angle), 0.0])
        centre = axis * (radius - wall / 2) + [0.0, 0.0, tcp]
        grasps.append((centre, axis, 2 * wall))
    return grasps
