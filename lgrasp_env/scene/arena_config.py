"""Geometry of the tabletop arena shared by every scene."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ArenaConfig:
    """Table, workspace and overhead camera. World frame: the arm base at the origin on the
    table's near edge, x pointing away from the robot, z up, table top at z = 0."""

    table_half_size: tuple[float, float, float] = (0.55, 0.6, 0.025)
    """Half extents of the table top slab (m)."""
    table_center_xy: tuple[float, float] = (0.4, 0.0)
    """Table top centre in the world (m)."""
    table_height: float = 0.75
    """Height of the table top above the floor (m)."""
    workspace_center: tuple[float, float] = (0.5, 0.0)
    """Centre of the region where objects are placed (m); every point is reachable top-down."""
    workspace_half_size: tuple[float, float] = (0.14, 0.19)
    """Half extents (x, y) of the placement region (m)."""
    camera_height: float = 0.68
    """Height of the overhead camera above the table (m)."""
    camera_fovy_deg: float = 42.5
    """Vertical field of view (deg), close to a RealSense D435's colour camera (42°)."""
    image_size: tuple[int, int] = (224, 224)
    """Observation image (height, width) in pixels."""
