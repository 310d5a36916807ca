"""Table footprints of objects as convex polygons, for placing clutter without bounding circles.

A footprint is the 2-D convex hull of an object's collision geometry seen from above in one
resting pose, about the object origin (before the random yaw). A long box lying flat covers a
rectangle, not the disc around its corners, so polygons pack several household objects into a
workspace where circles fit two or three. Built once per (object, resting pose), then cached.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from lgrasp_env.objects.object_model import CollisionGeom, ObjectModel

CIRCLE_POINTS = 32  # points on each circle of a round primitive
SPHERE_POINTS = 200  # points on a sphere (capsule ends, ellipsoids)


def _rotation(quat: tuple[float, ...]) -> np.ndarray:
    from lgrasp_env.scene.object_placement import quat_to_matrix

    return quat_to_matrix(quat)


def _circle(radius: float, z: float) -> np.ndarray:
    # Circumscribed polygon: its edges touch the circle, so the hull never cuts the shape.
    angles = np.linspace(0.0, 2 * math.pi, CIRCLE_POINTS, endpoint=False)
    r = radius / math.cos(math.pi / CIRCLE_POINTS)
    return np.stack([r * np.cos(angles), r * np.sin(angles), np.full(CIRCLE_POINTS, z)], axis=1)


def _sphere(radii: np.ndarray) -> np.ndarray:
    # Fibonacci sphere, pushed out by the worst gap between neighbours so it encloses the shape.
    i = np.arange(SPHERE_POINTS) + 0.5
    polar = np.arccos(1 - 2 * i / SPHERE_POINTS)
    azimuth = math.pi * (1 + 5**0.5) * i
    unit = np.stack(
        [np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)], axis=1
    )
    return unit * radii * 1.03


def _mesh_vertices(path) -> np.ndarray:
    """A hull file's vertices. OBJ (what the object pipelines write) is read directly: an env
    that packs footprints would otherwise import trimesh, and with it scipy, shapely and
    networkx, ~60 MB in every env process; other formats go through trimesh."""
    if str(path).lower().endswith(".obj"):
        with open(path) as obj:
            rows = [line.split()[1:4] for line in obj if line.startswith("v ")]
        if not rows:
            raise ValueError(f"{path}: no vertices ('v x y z' lines) in this OBJ file")
        return np.array(rows, dtype=np.float64)
    import trimesh

    mesh = trimesh.load(str(path), force="mesh", process=False)
    return np.asarray(mesh.vertices, dtype=np.float64)


def geom_points(geom: CollisionGeom) -> np.ndarray:
    """Points (N, 3) in the object frame whose convex hull contains the geom."""
    size = np.asarray(geom.size, dtype=np.float64)
    if geom.type == "mesh":
        if geom.mesh_file is None:
            raise ValueError("a mesh collision geom needs mesh_file for its footprint")
        local = _mesh_vertices(geom.mesh_file)
    elif geom.type == "box":
        local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        local = local * size[:3]
    elif geom.type == "cylinder":
        local = np.concatenate([_circle(size[0], -size[1]), _circle(size[0], size[1])])
    elif geom.type == "sphere":
        local = _sphere(np.full(3, size[0]))
    elif geom.type == "capsule":
        ball = _sphere(np.full(3, size[0]))
        local = np.concatenate([ball + [0, 0, -size[1]], ball + [0, 0, size[1]]])
    elif geom.type == "ellipsoid":
        local = _sphere(size[:3])
    else:
        raise ValueError(
            f"no footprint for collision geom type {geom.type!r}; valid: "
            "box, cylinder, sphere, capsule, ellipsoid, mesh"
        )
    return local @ _rotation(geom.quat).T + np.asarray(geom.pos)


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Convex hull (K, 2) of 2-D points, anticlockwise (Andrew's monotone chain)."""
    pts = np.unique(np.round(np.asarray(points, dtype=np.float64), 9), axis=0)
    if len(pts) < 3:
        return pts

    def half(sequence: np.ndarray) -> list[np.ndarray]:
        chain: list[np.ndarray] = []
        for p in sequence:
            while len(chain) >= 2:
                a, b = chain[-2], chain[-1]
                if (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) > 0:
                    break
                chain.pop()
            chain.append(p)
        return chain

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


@lru_cache(maxsize=4096)
def _object_points(obj_id: str, collision: tuple[CollisionGeom, ...]) -> np.ndarray:
    return np.concatenate([geom_points(g) for g in collision])


def footprint(obj: ObjectModel, pose_index: int) -> np.ndarray:
    """The object's footprint (K, 2) in resting pose ``pose_index``, about its origin (m)."""
    return _footprint(obj.id, obj.collision, obj.resting_poses[pose_index].quat)


@lru_cache(maxsize=16384)
def _footprint(
    obj_id: str, collision: tuple[CollisionGeom, ...], quat: tuple[float, float, float, float]
) -> np.ndarray:
    points = _object_points(obj_id, collision) @ _rotation(quat).T
    hull = convex_hull_2d(points[:, :2])
    hull.setflags(write=False)  # shared through the cache
    return hull


def rotate_2d(polygon: np.ndarray, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return polygon @ np.array([[c, s], [-s, c]])


def edge_normals(polygon: np.ndarray) -> np.ndarray:
    """Unit outward normals (K, 2) of an anticlockwise polygon's edges (degenerate ones dropped)."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    lengths = np.linalg.norm(normals, axis=1)
    keep = lengths > 1e-12
    return normals[keep] / lengths[keep, None]


def polygons_overlap(a: np.ndarray, b: np.ndarray, gap: float = 0.0) -> bool:
    """Whether convex polygons ``a`` and ``b`` (world xy) come closer than ``gap`` (m).

    Separating-axis test on both polygons' edge normals, each interval widened by ``gap``:
    exact for ``gap`` = 0, slightly conservative near corners otherwise.
    """
    return FootprintCollider(a, [(b, edge_normals(b))], gap).hits(np.zeros(2))


class FootprintCollider:
    """Separating-axis tests of one footprint shape, translated, against placed footprints.

    Everything that depends on the shape's orientation is projected once at construction, so
    each translation costs one small matrix-vector product (placement tries many of them).
    """

    def __init__(
        self, shape: np.ndarray, placed: list[tuple[np.ndarray, np.ndarray]], gap: float
    ) -> None:
        own = edge_normals(shape)
        axes, shape_lo, shape_hi, other_lo, other_hi, starts = [], [], [], [], [], [0]
        for polygon, normals in placed:
            group = np.concatenate([own, normals])
            on_shape, on_other = shape @ group.T, polygon @ group.T
            axes.append(group)
            shape_lo.append(on_shape.min(axis=0))
            shape_hi.append(on_shape.max(axis=0))
            other_lo.append(on_other.min(axis=0))
            other_hi.append(on_other.max(axis=0))
            starts.append(starts[-1] + len(group))
        self.count, self.gap, self.starts = len(placed), gap, np.array(starts)
        if placed:
            self.axes = np.concatenate(axes)
            self.shape_lo, self.shape_hi = np.concatenate(shape_lo), np.concatenate(shape_hi)
            self.other_lo, self.other_hi = np.concatenate(other_lo), np.concatenate(other_hi)

    def _separated(self, offset: np.ndarray, rows: slice) -> np.ndarray:
        shift = self.axes[rows] @ offset
        return (self.shape_hi[rows] + shift + self.gap <= self.other_lo[rows]) | (
            self.other_hi[rows] + self.gap <= self.shape_lo[rows] + shift
        )

    def hits(self, offset: np.ndarray) -> bool:
        """Whether the shape moved by ``offset`` comes within ``gap`` of any placed footprint."""
        if self.count == 0:
            return False
        separated = self._separated(offset, slice(None))
        per_footprint = np.logical_or.reduceat(separated, self.starts[:-1])
        return not bool(per_footprint.all())

    def hits_one(self, offset: np.ndarray, index: int) -> bool:
        """Like ``hits``, against placed footprint ``index`` only."""
        rows = slice(int(self.starts[index]), int(self.starts[index + 1]))
        return not bool(self._separated(offset, rows).any())
