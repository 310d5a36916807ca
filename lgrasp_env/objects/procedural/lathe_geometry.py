"""Generalised lathe solids: a convex cross-section swept along z and scaled by a profile.

A circle gives bottles, cans and jars; a superellipse (exponent > 2) gives boxes and cartons
with rounded edges; a hollow variant (a wall of given thickness on a base) gives cups, mugs
and bowls. Every solid comes as a textured visual mesh (UVs: u around, v up) and as convex
collision hulls built analytically, so no convex decomposition is needed: consecutive
profile knots where the profile is concave form one hull, and a hollow wall is cut into
angular sectors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# The texture's middle band is the printed side; the bands above and below are plain colour
# (caps, inner walls, handles), so seams and caps never show a pattern.
SIDE_V = (0.15, 0.85)
PLAIN_V = 0.05


@dataclass(frozen=True)
class CrossSection:
    """Superellipse ``|x/a|^n + |y/b|^n = 1`` (n = 2: ellipse; n ≥ 6: rounded rectangle)."""

    half_x: float
    half_y: float
    exponent: float = 2.0

    def ring(self, count: int, scale: float = 1.0, inset: float = 0.0) -> np.ndarray:
        """``count + 1`` points (the seam repeated), shrunk by ``inset`` metres."""
        theta = np.linspace(0.0, 2 * np.pi, count + 1)
        c, s = np.cos(theta), np.sin(theta)
        power = 2.0 / self.exponent
        x = np.sign(c) * np.abs(c) ** power * max(self.half_x * scale - inset, 1e-4)
        y = np.sign(s) * np.abs(s) ** power * max(self.half_y * scale - inset, 1e-4)
        return np.stack([x, y], axis=1)


@dataclass
class MeshPart:
    """Vertices (m), UVs and triangle faces of one visual piece."""

    vertices: np.ndarray
    uv: np.ndarray
    faces: np.ndarray

    @staticmethod
    def concatenate(parts: list[MeshPart]) -> MeshPart:
        offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
        return MeshPart(
            np.concatenate([p.vertices for p in parts]),
            np.concatenate([p.uv for p in parts]),
            np.concatenate([p.faces + o for p, o in zip(parts, offsets, strict=True)]),
        )

    def transformed(self, rotation: np.ndarray, translation: np.ndarray) -> MeshPart:
        return MeshPart(self.vertices @ rotation.T + translation, self.uv, self.faces)


Hull = np.ndarray  # (N, 3) points whose convex hull is one collision piece


def _grid_faces(rows: int, cols: int) -> np.ndarray:
    """Quads of a (rows × cols) vertex grid as triangles (outward for ccw rings, z up)."""
    i, j = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    a = (i * cols + j).ravel()
    b, c, d = a + 1, a + cols, a + cols + 1
    return np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])


def _surface(section: CrossSection, z: np.ndarray, scale: np.ndarray, n: int, inset=0.0, v=None):
    rings = [section.ring(n, s, inset) for s in scale]
    vertices = np.concatenate(
        [np.column_stack([r, np.full(len(r), zi)]) for r, zi in zip(rings, z, strict=True)]
    )
    u = np.tile(np.linspace(0.0, 1.0, n + 1), len(z))
    if v is None:
        span = (z - z[0]) / max(z[-1] - z[0], 1e-9)
        v = SIDE_V[0] + (SIDE_V[1] - SIDE_V[0]) * span
    vv = np.repeat(np.broadcast_to(v, z.shape), n + 1)
    return MeshPart(vertices, np.column_stack([u, vv]), _grid_faces(len(z), n + 1))


def _cap(ring: np.ndarray, z: float, up: bool) -> MeshPart:
    centre = np.array([[0.0, 0.0, z]])
    vertices = np.concatenate([centre, np.column_stack([ring, np.full(len(ring), z)])])
    k = np.arange(1, len(ring))
    faces = (
        np.stack([np.zeros_like(k), k, k + 1], 1)
        if up
        else np.stack([np.zeros_like(k), k + 1, k], 1)
    )
    uv = np.column_stack([np.full(len(vertices), 0.5), np.full(len(vertices), PLAIN_V)])
    return MeshPart(vertices, uv, faces)


def concave_runs(z: np.ndarray, scale: np.ndarray) -> list[tuple[int, int]]:
    """Maximal knot runs ``(i, j)`` over which the profile lies on or above its chord, so
    the hull of the rings at ``i..j`` equals the solid between them (within 1 mm)."""
    runs, start = [], 0
    while start < len(z) - 1:
        end = start + 1
        while end + 1 < len(z):
            t = (z[start : end + 2] - z[start]) / (z[end + 1] - z[start])
            chord = scale[start] + t * (scale[end + 1] - scale[start])
            if np.any(scale[start : end + 2] < chord - 0.02):
                break
            end += 1
        runs.append((start, end))
        start = end
    return runs


def solid_lathe(section: CrossSection, z, scale, n: int = 48) -> tuple[MeshPart, list[Hull]]:
    """A closed solid of revolution-like shape from profile knots ``(z, scale)``."""
    z, scale = np.asarray(z, float), np.asarray(scale, float)
    side = _surface(section, z, scale, n)
    parts = [
        side,
        _cap(section.ring(n, scale[0]), z[0], False),
        _cap(section.ring(n, scale[-1]), z[-1], True),
    ]
    hull_rings = [
        np.column_stack([section.ring(24, s)[:-1], np.full(24, zi)])
        for s, zi in zip(scale, z, strict=True)
    ]
    hulls = [np.concatenate(hull_rings[i : j + 1]) for i, j in concave_runs(z, scale)]
    return MeshPart.concatenate(parts), hulls


def hollow_lathe(
    section: CrossSection, z, scale, wall: float, base: float, sectors: int = 8, n: int = 48
) -> tuple[MeshPart, list[Hull]]:
    """An open-topped vessel: outer surface, inner surface ``wall`` inside, a ``base`` thick
    bottom. Hulls: the base, then each angular sector of the wall per concave run."""
    z, scale = np.asarray(z, float), np.asarray(scale, float)
    inner_z = np.concatenate([[z[0] + base], z[1:]]) if z[1] > z[0] + base else z.copy()
    inner_z[0] = z[0] + base
    outer = _surface(section, z, scale, n)
    inner = _surface(section, inner_z, scale, n, inset=wall, v=np.full(len(z), PLAIN_V))
    inner.faces = inner.faces[:, ::-1]  # facing the inside
    top_out, top_in = section.ring(n, scale[-1]), section.ring(n, scale[-1], wall)
    rim_vertices = np.concatenate(
        [
            np.column_stack([top_out, np.full(n + 1, z[-1])]),
            np.column_stack([top_in, np.full(n + 1, z[-1])]),
        ]
    )
    rim = MeshPart(
        rim_vertices,
        np.column_stack([np.zeros(2 * n + 2) + 0.5, np.full(2 * n + 2, PLAIN_V)]),
        _grid_faces(2, n + 1)[:, ::-1],
    )
    floor = _cap(section.ring(n, scale[0], wall), z[0] + base, True)
    bottom = _cap(section.ring(n, scale[0]), z[0], False)
    mesh = MeshPart.concatenate([outer, inner, rim, floor, bottom])

    fine = 8 * sectors
    base_hull = np.concatenate(
        [
            np.column_stack([section.ring(24, scale[0])[:-1], np.full(24, h)])
            for h in (z[0], z[0] + base)
        ]
    )
    hulls = [base_hull]
    for i, j in concave_runs(z, scale):
        for k in range(sectors):
            cut = slice(k * fine // sectors, (k + 1) * fine // sectors + 1)
            pieces = []
            for knot in range(i, j + 1):
                zk = max(z[knot], z[0] + base * 0.5)
                for inset in (0.0, wall):
                    ring = section.ring(fine, scale[knot], inset)[cut]
                    pieces.append(np.column_stack([ring, np.full(len(ring), zk)]))
            hulls.append(np.concatenate(pieces))
    return mesh, hulls


def tube(points: np.ndarray, radius: float, n: int = 16) -> tuple[MeshPart, list[Hull]]:
    """A tube of ``radius`` along a polyline (a mug handle): visual sweep, one hull per segment."""
    rings, hulls = [], []
    for index, p in enumerate(points):
        tangent = points[min(index + 1, len(points) - 1)] - points[max(index - 1, 0)]
        tangent /= np.linalg.norm(tangent)
        side = np.cross(tangent, [0.0, 1.0, 0.0])
        if np.linalg.norm(side) < 1e-6:
            side = np.cross(tangent, [1.0, 0.0, 0.0])
        side /= np.linalg.norm(side)
        other = np.cross(tangent, side)
        theta = np.linspace(0.0, 2 * np.pi, n + 1)
        rings.append(p + radius * (np.outer(np.cos(theta), side) + np.outer(np.sin(theta), other)))
    for a, b in zip(rings[:-1], rings[1:], strict=True):
        hulls.append(np.concatenate([a[:-1], b[:-1]]))
    vertices = np.concatenate(rings)
    uv = np.column_stack([np.full(len(vertices), 0.5), np.full(len(vertices), PLAIN_V)])
    return MeshPart(vertices, uv, _grid_faces(len(points), n + 1)), hulls
