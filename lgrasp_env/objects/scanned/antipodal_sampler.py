"""Antipodal grasp candidates on convex collision hulls, executable top-down in a resting pose.

Works in the *table frame* of one resting pose (object rotated by the pose, origin at the
pose height above the table, z up). A candidate's closing axis is horizontal there, because
the executor closes a top-down gripper along the table plane. Contacts are found exactly on
the hulls: the closing line's first entry into and last exit from their union, which is
where two pads closing from outside touch first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lgrasp_env.objects.object_model import GraspLabel

PAD_WIDTH = 0.022  # 2F-85 pad extent across the closing axis (the rectangle's jaw height)
# How far the 2F-85's lowest point reaches past the TCP when its pads are this far apart
# (opening m, depth m), measured on the Menagerie model: the pads swing down as they close.
FINGERTIP_DEPTH = (
    (0.0009, 0.0247),
    (0.0182, 0.0248),
    (0.0364, 0.0234),
    (0.0538, 0.0207),
    (0.0702, 0.0167),
    (0.0852, 0.0115),
)


def fingertip_depth(opening: float) -> float:
    """Depth of the fingertips below the TCP (m) when closed on an object ``opening`` wide."""
    widths, depths = zip(*FINGERTIP_DEPTH, strict=True)
    return float(np.interp(opening, widths, depths))


@dataclass(frozen=True)
class AntipodalConfig:
    """Antipodal sampling parameters."""

    n_surface_points: int = 3000
    """Surface samples per resting pose (each seeds one closing line)."""
    friction: float = 0.6
    """Friction coefficient of the friction-cone test (below the simulated one, for margin)."""
    max_opening: float = 0.080
    """Largest contact distance (m): the 85 mm stroke minus a margin for the approach."""
    min_opening: float = 0.004
    """Smallest contact distance (m)."""
    min_normal_horizontal: float = 0.5
    """Seed points need a normal at least this horizontal (|n_xy|) to seed a line."""
    table_clearance: float = 0.004
    """Fingertips must stay this far above the table (m), see ``fingertip_depth``."""
    palm_depth: float = 0.040
    """The palm sits this far above the grasp centre (m): nothing under it may be higher."""
    palm_half_width: float = 0.04
    """Half-size of the palm footprint across the closing axis (m)."""
    palm_half_length: float = 0.075
    """Half-size of the palm and linkage footprint along the closing axis (m)."""
    min_separation: float = 0.008
    """Candidates closer than this (centre distance, m) with similar axes are duplicates."""
    min_axis_angle_deg: float = 15.0
    """Axes closer than this count as similar."""
    max_candidates: int = 16
    """Candidates per resting pose passed on to simulation."""


@dataclass(frozen=True)
class ConvexParts:
    """Half-space form of convex hulls: hull k is {x : normals[k] @ x <= offsets[k]}."""

    normals: tuple[np.ndarray, ...]
    offsets: tuple[np.ndarray, ...]

    @classmethod
    def from_hulls(cls, hulls: list[tuple[np.ndarray, np.ndarray]]) -> ConvexParts:
        """From ``[(vertices, faces), ...]`` of convex, outward-wound triangle meshes."""
        normals, offsets = [], []
        for vertices, faces in hulls:
            tri = vertices[faces]
            n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            length = np.linalg.norm(n, axis=1)
            keep = length > 1e-12
            n = n[keep] / length[keep, None]
            normals.append(n)
            offsets.append(np.einsum("ij,ij->i", n, tri[keep, 0]))
        return cls(tuple(normals), tuple(offsets))

    def rotated(self, rotation: np.ndarray, translation: np.ndarray) -> ConvexParts:
        """The same hulls after ``x -> rotation @ x + translation``."""
        normals = tuple(n @ rotation.T for n in self.normals)
        offsets = tuple(o + n @ translation for n, o in zip(normals, self.offsets, strict=True))
        return ConvexParts(normals, offsets)

    def line_contacts(self, point: np.ndarray, direction: np.ndarray):
        """First entry and last exit of the line ``point + t * direction`` through the union.

        Returns ``(t_in, normal_in, t_out, normal_out)`` or None when the line misses.
        """
        best_in, best_out = (np.inf, None), (-np.inf, None)
        for n, o in zip(self.normals, self.offsets, strict=True):
            denom = n @ direction
            rhs = o - n @ point
            parallel = np.abs(denom) < 1e-12
            if np.any(parallel & (rhs < 0)):
                continue  # the line runs outside one of this hull's planes
            with np.errstate(divide="ignore", invalid="ignore"):
                t = rhs / denom
            entering, leaving = (denom < 0) & ~parallel, (denom > 0) & ~parallel
            if not entering.any() or not leaving.any():
                continue
            i_in = np.flatnonzero(entering)[np.argmax(t[entering])]
            i_out = np.flatnonzero(leaving)[np.argmin(t[leaving])]
            if t[i_in] >= t[i_out]:
                continue
            if t[i_in] < best_in[0]:
                best_in = (t[i_in], n[i_in])
            if t[i_out] > best_out[0]:
                best_out = (t[i_out], n[i_out])
        if best_in[1] is None:
            return None
        return best_in[0], best_in[1], best_out[0], best_out[1]


def sample_antipodal_grasps(
    hulls: list[tuple[np.ndarray, np.ndarray]],
    pose_rotation: np.ndarray,
    pose_height: float,
    rng: np.random.Generator,
    config: AntipodalConfig,
) -> list[GraspLabel]:
    """Antipodal top-down candidates for one resting pose, in the OBJECT frame.

    ``hulls`` are in the object frame; ``pose_rotation`` maps the object frame into the
    table frame and ``pose_height`` lifts the origin above the table.
    """
    rotation = np.asarray(pose_rotation, dtype=np.float64)
    lift = np.array([0.0, 0.0, pose_height])
    parts = ConvexParts.from_hulls(hulls).rotated(rotation, lift)
    points, normals = _surface_samples(hulls, rotation, lift, rng, config.n_surface_points)
    cos_cone = np.cos(np.arctan(config.friction))
    candidates: list[tuple[float, np.ndarray, np.ndarray, float]] = []
    for point, normal in zip(points, normals, strict=True):
        horizontal = np.array([-normal[0], -normal[1], 0.0])
        length = np.linalg.norm(horizontal)
        if length < config.min_normal_horizontal:
            continue
        axis = horizontal / length
        hit = parts.line_contacts(point, axis)
        if hit is None:
            continue
        t_in, n_in, t_out, n_out = hit
        opening = t_out - t_in
        if not config.min_opening <= opening <= config.max_opening:
            continue
        # Friction cones: the closing force (along the axis) must lie inside both cones.
        cos_1, cos_2 = float(-n_in @ axis), float(n_out @ axis)
        if min(cos_1, cos_2) < cos_cone:
            continue
        center = point + axis * (t_in + t_out) / 2
        if center[2] < fingertip_depth(opening) + config.table_clearance:
            continue  # the fingertips would hit the table
        if _top_under_palm(points, center, axis, config) > center[2] + config.palm_depth:
            continue  # the palm would hit the object before the pads reach the centre
        candidates.append((min(cos_1, cos_2), center, axis, float(opening)))
    chosen = _diverse_subset(candidates, rng, config)
    labels = []
    for quality, center, axis, opening in chosen:
        center_obj = rotation.T @ (center - lift)
        axis_obj = rotation.T @ axis
        labels.append(
            GraspLabel(
                center=tuple(float(c) for c in center_obj),  # type: ignore[arg-type]
                axis=tuple(float(a) for a in axis_obj),  # type: ignore[arg-type]
                opening=opening,
                jaw_height=PAD_WIDTH,
                quality=float(quality),
            )
        )
    return labels


def _top_under_palm(points, center, axis, config) -> float:
    """Highest surface sample under the gripper's footprint centred at ``center``."""
    local = points - center
    across = np.array([-axis[1], axis[0], 0.0])
    under = (np.abs(local @ axis) <= config.palm_half_length) & (
        np.abs(local @ across) <= config.palm_half_width
    )
    return float(points[under, 2].max()) if under.any() else -np.inf


def _surface_samples(hulls, rotation, lift, rng, count):
    """Area-weighted points and outward normals on the hull surfaces (table frame)."""
    tris = np.concatenate([v[f] for v, f in hulls]) @ rotation.T + lift
    cross = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    area = np.linalg.norm(cross, axis=1)
    keep = area > 1e-14
    tris, cross, area = tris[keep], cross[keep], area[keep]
    face = rng.choice(len(tris), size=count, p=area / area.sum())
    u, v = rng.random(count), rng.random(count)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tris[face]
    points = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    return points, cross[face] / area[face, None]


def _diverse_subset(candidates, rng, config):
    """Best-quality-first greedy pick of non-duplicate candidates, at most max_candidates."""
    if not candidates:
        return []
    # Random tie-breaking among equal qualities (flat faces give many exact ties).
    keys = np.array([c[0] for c in candidates]) + 1e-6 * rng.random(len(candidates))
    cos_similar = np.cos(np.radians(config.min_axis_angle_deg))
    chosen: list[tuple[float, np.ndarray, np.ndarray, float]] = []
    for index in np.argsort(-keys):
        cand = candidates[index]
        duplicate = any(
            np.linalg.norm(cand[1] - c[1]) < config.min_separation
            and abs(float(cand[2] @ c[2])) > cos_similar
            for c in chosen
        )
        if not duplicate:
            chosen.append(cand)
        if len(chosen) >= config.max_candidates:
            break
    return chosen
