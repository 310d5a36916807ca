"""The build pipeline for one scanned-object folder → a cached, MuJoCo-ready ObjectModel.

load (trimesh, UVs kept) → unit check → re-centre on the bounding box → CoACD hulls →
stable resting poses → settle check in MuJoCo → antipodal candidates per pose → grasp
validation with the real 2F-85 → cache entry.
"""

from __future__ import annotations

import dataclasses
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lgrasp_env.exceptions import AssetError
from lgrasp_env.objects.object_model import CollisionGeom, ObjectModel, VisualSpec
from lgrasp_env.objects.scanned.antipodal_sampler import AntipodalConfig, sample_antipodal_grasps
from lgrasp_env.objects.scanned.asset_cache import AssetCache
from lgrasp_env.objects.scanned.convex_decomposition import (
    CoacdConfig,
    decompose_convex,
    hulls_center_of_mass,
    write_hull,
)
from lgrasp_env.objects.scanned.grasp_validation import (
    GraspValidator,
    ValidationConfig,
    validate_grasps,
)
from lgrasp_env.objects.scanned.mesh_loading import find_mesh_files, load_textured_mesh
from lgrasp_env.objects.scanned.object_meta import read_object_meta
from lgrasp_env.objects.scanned.resting_poses import (
    RestingPoseConfig,
    compute_resting_poses,
    quat_to_matrix,
)
from lgrasp_env.objects.scanned.validation_scene import settle

DEFAULT_FRICTION = (1.0, 0.01, 0.0001)


@dataclass(frozen=True)
class BuildConfig:
    """Everything that determines a built object (all of it enters the cache key)."""

    coacd: CoacdConfig = field(default_factory=CoacdConfig)
    """Convex decomposition."""
    poses: RestingPoseConfig = field(default_factory=RestingPoseConfig)
    """Which resting poses to keep."""
    antipodal: AntipodalConfig = field(default_factory=AntipodalConfig)
    """Grasp candidate sampling."""
    validation: ValidationConfig = field(default_factory=ValidationConfig)
    """Simulated grasp check."""
    validate: bool = True
    """Validate candidates in MuJoCo (False: keep every antipodal candidate)."""
    density: float = 250.0
    """kg/m^3 for the mass when meta.json gives none: packages are partly air (YCB's cracker
    box is ~200, its cans ~1000), and the simulated 2F-85 drops a solid-density cracker box."""
    max_settle_tilt_deg: float = 10.0
    """A resting pose that tips over by more than this when dropped is discarded."""
    seed: int = 0
    """Seed of the one generator used for all sampling."""


@dataclass(frozen=True)
class BuildReport:
    """Per-object numbers for the build log."""

    object_id: str
    hulls: int
    seconds: float
    poses: int
    sampled: int
    validated: int
    cached: bool
    reasons: dict[str, int] = field(default_factory=dict)

    @property
    def ratio(self) -> float:
        return self.validated / self.sampled if self.sampled else 0.0


def cache_key(folder: Path, config: BuildConfig) -> str:
    """Key of ``folder``'s entry: its mesh, material, texture and meta.json, and ``config``."""
    files = list(find_mesh_files(folder).all)
    meta = folder / "meta.json"
    if meta.is_file():
        files.append(meta)
    return AssetCache.key(files, config)


def build_object(
    folder: str | Path,
    config: BuildConfig | None = None,
    cache: AssetCache | None = None,
    rebuild: bool = False,
) -> tuple[ObjectModel, BuildReport]:
    """Build (or load from the cache) the object in ``folder``."""
    folder = Path(folder)
    config = config or BuildConfig()
    cache = cache or AssetCache()
    key = cache_key(folder, config)
    if not rebuild:
        hit = cache.load(folder.name, key)
        if hit is not None:
            return hit[0], _report(folder.name, hit[1], cached=True)
    model, stats = cache.store(
        folder.name, key, lambda tmp: _build_into(folder, config, tmp), replace=rebuild
    )
    return model, _report(folder.name, stats, cached=False)


def _report(object_id: str, stats: dict[str, Any], cached: bool) -> BuildReport:
    return BuildReport(
        object_id=object_id,
        hulls=stats.get("hulls", 0),
        seconds=stats.get("seconds", 0.0),
        poses=stats.get("poses", 0),
        sampled=stats.get("sampled", 0),
        validated=stats.get("validated", 0),
        cached=cached,
        reasons=stats.get("reasons", {}),
    )


def _build_into(folder: Path, config: BuildConfig, out: Path) -> tuple[ObjectModel, dict[str, Any]]:
    start = time.perf_counter()
    meta = read_object_meta(folder)
    files = find_mesh_files(folder)
    mesh = load_textured_mesh(files)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))  # object frame: bounding-box centre

    hulls = decompose_convex(mesh, config.coacd)
    collision = []
    for index, hull in enumerate(hulls):
        path = out / f"hull_{index}.obj"
        write_hull(hull, path)
        collision.append(CollisionGeom(type="mesh", mesh_file=path, volume=float(hull.volume)))
    write_textured_obj(mesh, out / "visual.obj")
    shutil.copyfile(files.texture, out / "texture.png")

    import trimesh

    union = trimesh.util.concatenate(hulls)
    volume = float(sum(h.volume for h in hulls))
    mass = meta.mass if meta.mass is not None else volume * (meta.density or config.density)
    half = np.maximum(np.abs(mesh.bounds).max(axis=0), np.abs(union.bounds).max(axis=0))
    candidate_poses = compute_resting_poses(
        union.convex_hull, hulls_center_of_mass(hulls), config.poses
    )
    model = ObjectModel(
        id=meta.id,
        name=meta.name,
        category=meta.category,
        colors=meta.colors,
        synonyms=meta.synonyms,
        collision=tuple(collision),
        resting_poses=tuple(candidate_poses),
        mass=float(mass),
        visual=VisualSpec(mesh_file=out / "visual.obj", texture_file=out / "texture.png"),
        friction=meta.friction or DEFAULT_FRICTION,
        extent=tuple(float(2 * h) for h in half),  # type: ignore[arg-type]
        source=meta.source,
    )
    poses = _stable_poses(model, config, files.mesh)
    model = dataclasses.replace(model, resting_poses=tuple(poses))

    rng = np.random.default_rng(config.seed)
    hull_arrays = [(np.asarray(h.vertices), np.asarray(h.faces)) for h in hulls]
    validator = GraspValidator(model, config.validation) if config.validate else None
    sampled = validated = 0
    reasons: dict[str, int] = {}
    labelled = []
    for pose in poses:
        labels = sample_antipodal_grasps(
            hull_arrays, quat_to_matrix(pose.quat), pose.height, rng, config.antipodal
        )
        sampled += len(labels)
        if validator is not None:
            labels, counts = validate_grasps(model, pose, labels, validator)
            for reason, count in counts.items():
                reasons[reason] = reasons.get(reason, 0) + count
        validated += len(labels)
        labelled.append(dataclasses.replace(pose, grasps=tuple(labels)))
    model = dataclasses.replace(model, resting_poses=tuple(labelled))
    stats = {
        "hulls": len(hulls),
        "seconds": round(time.perf_counter() - start, 2),
        "poses": len(labelled),
        "sampled": sampled,
        "validated": validated,
        "reasons": reasons,
    }
    return model, stats


def _stable_poses(model: ObjectModel, config: BuildConfig, mesh_file: Path):
    """Resting poses that stay put when dropped; any MuJoCo warning is a build error."""
    kept = []
    for pose in model.resting_poses:
        result = settle(model, pose)
        if result.warnings:
            raise AssetError(
                f"{mesh_file}: MuJoCo raised {result.warnings} warning(s) while the object "
                "settled on the table"
            )
        if result.stable(config.max_settle_tilt_deg):
            kept.append(pose)
    if not kept:
        raise AssetError(f"{mesh_file}: no resting pose stays put when dropped on the table")
    total = sum(p.probability for p in kept)
    return [dataclasses.replace(p, probability=p.probability / total) for p in kept]


def write_textured_obj(mesh, path: Path) -> None:
    """Minimal OBJ with positions, UVs and faces (v/vt), as MuJoCo reads it."""
    vertices = np.asarray(mesh.vertices)
    uv = np.asarray(mesh.visual.uv)
    faces = np.asarray(mesh.faces) + 1
    with path.open("w") as f:
        np.savetxt(f, vertices, fmt="v %.6f %.6f %.6f")
        np.savetxt(f, uv, fmt="vt %.6f %.6f")
        np.savetxt(f, np.repeat(faces, 2, axis=1), fmt="f %d/%d %d/%d %d/%d")
