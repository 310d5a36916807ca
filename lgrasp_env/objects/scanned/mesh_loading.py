"""Loading a textured scanned mesh (OBJ + MTL + PNG) with trimesh, with clear errors."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lgrasp_env.exceptions import AssetError

if TYPE_CHECKING:
    import trimesh

MESH_FILE = "textured.obj"
MTL_FILE = "textured.mtl"
TEXTURE_FILE = "texture_map.png"
# Anything outside this is a unit mistake (mm or inches), not a graspable household object.
MIN_EXTENT = 0.01
MAX_EXTENT = 0.40


@dataclass(frozen=True)
class MeshFiles:
    """The three files of a YCB google_16k style folder."""

    mesh: Path
    material: Path
    texture: Path

    @property
    def all(self) -> tuple[Path, ...]:
        return (self.mesh, self.material, self.texture)


def find_mesh_files(folder: Path) -> MeshFiles:
    """Locate the OBJ, its MTL and the texture the MTL names; raise naming what is missing."""
    mesh = folder / MESH_FILE
    if not mesh.is_file():
        raise AssetError(f"{mesh}: mesh file not found (expected the YCB layout {MESH_FILE})")
    material = _material_file(mesh)
    texture = _texture_file(material)
    return MeshFiles(mesh=mesh, material=material, texture=texture)


def _material_file(mesh: Path) -> Path:
    name = MTL_FILE
    with mesh.open("rb") as f:
        for raw in f:
            line = raw.decode("utf-8", errors="replace").strip()
            if line.startswith("mtllib"):
                name = line.split(maxsplit=1)[1].strip() if " " in line else name
                break
    material = mesh.parent / name
    if not material.is_file():
        raise AssetError(f"{material}: material file of {mesh} not found")
    return material


def _texture_file(material: Path) -> Path:
    name = None
    for line in material.read_text(errors="replace").splitlines():
        parts = line.split()
        if parts and parts[0].lower() == "map_kd" and len(parts) > 1:
            name = parts[-1]
            break
    if name is None:
        raise AssetError(f"{material}: names no texture (no 'map_Kd' line)")
    texture = material.parent / name
    if not texture.is_file():
        raise AssetError(f"{texture}: texture named by {material} not found")
    if texture.suffix.lower() != ".png":
        raise AssetError(f"{texture}: texture must be a PNG for MuJoCo, got {texture.suffix!r}")
    return texture


def load_textured_mesh(files: MeshFiles) -> trimesh.Trimesh:
    """Load the OBJ keeping UVs; check it has faces, UVs and a plausible size (metres)."""
    import trimesh

    try:
        # process=False keeps the per-corner UV layout that the texture relies on.
        mesh = trimesh.load(files.mesh, force="mesh", process=False)
    except Exception as error:  # trimesh raises many types for a broken file
        raise AssetError(f"{files.mesh}: could not be read as an OBJ mesh ({error})") from error
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise AssetError(f"{files.mesh}: contains no triangles (corrupt or empty OBJ)")
    if not np.all(np.isfinite(mesh.vertices)):
        raise AssetError(f"{files.mesh}: has non-finite vertex coordinates")
    uv = getattr(mesh.visual, "uv", None)
    if uv is None or len(uv) != len(mesh.vertices):
        raise AssetError(f"{files.mesh}: has no texture coordinates (vt) for {files.texture.name}")
    check_extent(mesh, files.mesh)
    check_texture(files.texture)
    return mesh


def check_texture(texture: Path) -> None:
    """Decode the PNG the way the scene will (MuJoCo), so a broken one is named here and not
    later as the temporary copy inside a half-built cache entry."""
    import mujoco

    spec = mujoco.MjSpec()
    spec.add_texture(name="texture", type=mujoco.mjtTexture.mjTEXTURE_2D, file=str(texture))
    try:
        spec.compile()
    except ValueError as error:
        reason = str(error).splitlines()[0].removeprefix("Error: ")
        raise AssetError(f"{texture}: texture is not a PNG MuJoCo can decode ({reason})") from None


def check_extent(mesh: trimesh.Trimesh, path: Path) -> None:
    """Reject meshes whose size says the units are wrong (expected metres)."""
    extent = mesh.extents
    largest = float(np.max(extent))
    if not MIN_EXTENT <= largest <= MAX_EXTENT:
        raise AssetError(
            f"{path}: absurd scale: largest extent {largest:.4g} m is outside "
            f"[{MIN_EXTENT}, {MAX_EXTENT}] m; meshes must be in metres "
            f"(extent {np.round(extent, 4).tolist()})"
        )
