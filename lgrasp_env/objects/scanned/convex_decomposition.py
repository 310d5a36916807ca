"""Convex decomposition of a scanned mesh with CoACD, and writing the hulls for MuJoCo."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lgrasp_env.exceptions import AssetError

if TYPE_CHECKING:
    import trimesh

MIN_HULL_VOLUME = 1e-9  # m^3; slivers below this only slow collision down


@dataclass(frozen=True)
class CoacdConfig:
    """CoACD parameters (passed straight to ``coacd.run_coacd``)."""

    threshold: float = 0.05
    """Concavity threshold: larger is coarser (fewer hulls)."""
    max_convex_hull: int = 12
    """Upper bound on the number of hulls (hulls are merged down to it)."""
    preprocess_mode: str = "auto"
    """Manifold pre-processing: 'auto', 'on' or 'off'."""
    preprocess_resolution: int = 30
    """Voxel resolution of the manifold pre-processing."""
    resolution: int = 1000
    """Sampling resolution of the Hausdorff concavity metric."""
    mcts_nodes: int = 15
    """Child nodes per MCTS expansion."""
    mcts_iterations: int = 80
    """MCTS iterations per cut."""
    mcts_max_depth: int = 2
    """MCTS search depth."""
    decimate: bool = True
    """Limit each hull's vertex count to ``max_ch_vertex``."""
    max_ch_vertex: int = 64
    """Vertices per hull when decimating."""
    seed: int = 0
    """CoACD's random seed, so builds are reproducible."""


def run_coacd(mesh: trimesh.Trimesh, config: CoacdConfig) -> list[tuple[np.ndarray, np.ndarray]]:
    """Raw CoACD call: ``[(vertices, faces), ...]``. Kept separate so tests can spy on it."""
    import coacd

    coacd.set_log_level("error")
    cmesh = coacd.Mesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces))
    return [(np.asarray(v), np.asarray(f)) for v, f in coacd.run_coacd(cmesh, **asdict(config))]


def decompose_convex(mesh: trimesh.Trimesh, config: CoacdConfig) -> list[trimesh.Trimesh]:
    """Convex hulls approximating ``mesh``, largest first; at most ``config.max_convex_hull``."""
    import trimesh

    # CoACD wants a clean triangle soup; the UV-split vertices of a textured mesh are merged.
    solid = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)
    hulls = []
    for vertices, faces in run_coacd(solid, config):
        hull = trimesh.Trimesh(vertices, faces).convex_hull
        if hull.volume > MIN_HULL_VOLUME:
            hulls.append(hull)
    if not hulls:
        raise AssetError("CoACD returned no non-degenerate convex hull")
    hulls.sort(key=lambda h: -h.volume)
    return hulls[: config.max_convex_hull]


def write_hull(hull: trimesh.Trimesh, path: Path) -> None:
    """Write one convex hull as a minimal OBJ (vertices and faces, metres)."""
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in hull.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in hull.faces]
    path.write_text("\n".join(lines) + "\n")


def hulls_center_of_mass(hulls: list[trimesh.Trimesh]) -> np.ndarray:
    """Volume-weighted centroid: where MuJoCo puts the CoM when mass splits by volume."""
    volumes = np.array([h.volume for h in hulls])
    centroids = np.array([h.center_mass for h in hulls])
    return (volumes[:, None] * centroids).sum(axis=0) / volumes.sum()
