"""Building one procedural object: geometry → files → settle check → antipodal grasps →
validation with the real 2F-85 → cache entry (``<cache>/procedural/<id>-<key>/``).

Cheap by construction: the hulls are analytic (no CoACD), the resting pose is the one the
shape was designed to stand in, and validation stops after the first few grasps that hold.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from lgrasp_env.objects.object_model import (
    CollisionGeom,
    GraspLabel,
    ObjectModel,
    RestingPose,
    VisualSpec,
)
from lgrasp_env.objects.procedural.object_spec import ProceduralSpec, unbuilt_model
from lgrasp_env.objects.procedural.shape_generator import rim_grasps, shape_geometry
from lgrasp_env.objects.procedural.texture_generator import make_texture, write_png
from lgrasp_env.objects.scanned.antipodal_sampler import (
    PAD_WIDTH,
    AntipodalConfig,
    sample_antipodal_grasps,
)
from lgrasp_env.objects.scanned.asset_cache import AssetCache
from lgrasp_env.objects.scanned.convex_decomposition import write_hull
from lgrasp_env.objects.scanned.grasp_validation import GraspValidator, ValidationConfig
from lgrasp_env.objects.scanned.object_builder import write_textured_obj
from lgrasp_env.objects.scanned.validation_scene import settle
from lgrasp_env.paths import cache_dir


@dataclass(frozen=True)
class ProceduralBuildConfig:
    """Everything besides the spec that determines a built object (part of the cache key)."""

    antipodal: AntipodalConfig = field(
        default_factory=lambda: AntipodalConfig(n_surface_points=800, max_candidates=8)
    )
    """Grasp candidate sampling (fewer surface samples than scanned meshes need)."""
    validation: ValidationConfig = field(default_factory=ValidationConfig)
    """The simulated grasp (the scanned pipeline's, unchanged)."""
    max_validated: int = 4
    """Stop validating once this many grasps held."""
    max_settle_tilt_deg: float = 10.0
    """The designed resting pose must not tip by more than this when dropped."""


def procedural_cache(root: Path | None = None) -> AssetCache:
    return AssetCache(Path(root) if root is not None else cache_dir() / "procedural")


# Bump when the build's output changes for the same spec and config.
BUILD_VERSION = 3


def cache_key(spec: ProceduralSpec, config: ProceduralBuildConfig) -> str:
    return AssetCache.key([], (BUILD_VERSION, spec, config))


def build_object(
    spec: ProceduralSpec,
    config: ProceduralBuildConfig | None = None,
    cache: AssetCache | None = None,
) -> tuple[ObjectModel, dict[str, Any]]:
    """The built object and its build stats (``cached`` True when it came from the cache)."""
    config = config or ProceduralBuildConfig()
    cache = cache or procedural_cache()
    key = cache_key(spec, config)
    hit = cache.load(spec.object_id, key)
    if hit is not None:
        return hit[0], {**hit[1], "cached": True}
    model, stats = cache.store(spec.object_id, key, lambda out: _build(spec, config, out))
    return model, {**stats, "cached": False}


def _build(spec: ProceduralSpec, config: ProceduralBuildConfig, out: Path):
    import trimesh

    start = time.perf_counter()
    mesh, hull_points = shape_geometry(spec.shape)
    every = np.concatenate([mesh.vertices, *hull_points])
    centre = (every.min(axis=0) + every.max(axis=0)) / 2  # object frame: bounding-box centre
    mesh.vertices = mesh.vertices - centre
    hulls = [trimesh.convex.convex_hull(points - centre) for points in hull_points]
    collision = []
    for index, hull in enumerate(hulls):
        path = out / f"hull_{index}.obj"
        write_hull(hull, path)
        collision.append(CollisionGeom(type="mesh", mesh_file=path, volume=float(hull.volume)))
    write_textured_obj(
        SimpleNamespace(
            vertices=mesh.vertices, faces=mesh.faces, visual=SimpleNamespace(uv=mesh.uv)
        ),
        out / "visual.obj",
    )
    write_png(make_texture(spec.appearance), out / "texture.png")

    lowest = float(min(h.vertices[:, 2].min() for h in hulls))
    half = np.abs(every - centre).max(axis=0)
    pose = RestingPose((1.0, 0.0, 0.0, 0.0), -lowest, 1.0)
    model = dataclasses.replace(
        unbuilt_model(spec),
        collision=tuple(collision),
        resting_poses=(pose,),
        visual=VisualSpec(mesh_file=out / "visual.obj", texture_file=out / "texture.png"),
        extent=tuple(float(2 * h) for h in half),  # type: ignore[arg-type]
    )
    stats: dict[str, Any] = {"hulls": len(hulls), "sampled": 0, "validated": 0, "reasons": {}}
    settled = settle(model, pose)
    stats["settle_tilt_deg"] = round(settled.tilt_deg, 2)
    labels = []
    if settled.stable(config.max_settle_tilt_deg):
        rng = np.random.default_rng([spec.set_seed, spec.index])
        arrays = [(np.asarray(h.vertices), np.asarray(h.faces)) for h in hulls]
        rim = rim_grasps(spec.shape)
        if rim:  # open vessels: across the wall (see rim_grasps)
            candidates = [
                GraspLabel(
                    tuple(float(v) for v in c - centre), tuple(float(v) for v in a), w, PAD_WIDTH
                )
                for c, a, w in rim
            ]
        else:
            candidates = sample_antipodal_grasps(
                arrays, np.eye(3), pose.height, rng, config.antipodal
            )
        stats["sampled"] = len(candidates)
        validator = GraspValidator(model, config.validation) if candidates else None
        for label in candidates:
            outcome = validator.validate(pose, label)
            stats["reasons"][outcome.reason] = stats["reasons"].get(outcome.reason, 0) + 1
            if outcome.success:
                labels.append(label)
                if len(labels) >= config.max_validated:
                    break
    else:
        stats["reasons"]["tipped_over"] = 1
    stats["validated"] = len(labels)
    stats["seconds"] = round(time.perf_counter() - start, 3)
    model = dataclasses.replace(
        model, resting_poses=(dataclasses.replace(pose, grasps=tuple(labels)),)
    )
    return model, stats
