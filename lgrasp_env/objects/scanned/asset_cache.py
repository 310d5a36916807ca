"""AssetCache: built objects on disk, keyed by source-file hash + build parameters.

An entry is a folder ``<cache>/scanned/<object id>-<key>/`` holding the MuJoCo-ready assets
and ``model.json``. It is written into a temporary folder and renamed into place only once
complete, so an error never leaves a partial entry and a reader never sees one.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import asdict
from pathlib import Path
from typing import Any

from lgrasp_env.objects.object_model import (
    CollisionGeom,
    GraspLabel,
    ObjectModel,
    RestingPose,
    VisualSpec,
)
from lgrasp_env.paths import cache_dir

# Bump when the pipeline's output changes for the same inputs and parameters.
PIPELINE_VERSION = 1
MODEL_FILE = "model.json"


class AssetCache:
    """Built objects under ``root`` (default: ``lgrasp_env.paths.cache_dir() / "scanned"``)."""

    def __init__(self, root: Path | None = None):
        self.root = Path(root) if root is not None else cache_dir() / "scanned"

    @staticmethod
    def key(files: Iterable[Path], params: Any) -> str:
        """sha256 over the files' bytes, the parameters' repr and the pipeline version."""
        digest = hashlib.sha256(f"v{PIPELINE_VERSION}|{params!r}".encode())
        for path in files:
            digest.update(path.name.encode())
            with path.open("rb") as f:
                for block in iter(lambda: f.read(1 << 20), b""):
                    digest.update(block)
        return digest.hexdigest()[:20]

    def entry(self, object_id: str, key: str) -> Path:
        return self.root / f"{object_id}-{key}"

    def load(self, object_id: str, key: str) -> tuple[ObjectModel, dict[str, Any]] | None:
        """The cached model and its build stats, or None when not built."""
        path = self.entry(object_id, key) / MODEL_FILE
        if not path.is_file():
            return None
        raw = json.loads(path.read_text())
        return model_from_dict(raw["model"], path.parent), raw.get("stats", {})

    def store(
        self,
        object_id: str,
        key: str,
        build: Callable[[Path], tuple[ObjectModel, dict[str, Any]]],
        replace: bool = False,
    ) -> tuple[ObjectModel, dict[str, Any]]:
        """Run ``build(tmp_dir)`` and move its output into place atomically.

        An entry that another process finished meanwhile is kept, and this build discarded:
        that process, or a third, may be reading its files (two benchmark workers building
        the same procedural object on a fresh cache). ``replace`` (a forced rebuild) swaps
        the old entry out instead."""
        self.root.mkdir(parents=True, exist_ok=True)
        self.remove_orphans()
        tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{os.getpid()}-{object_id}-", dir=self.root))
        # Named like a temporary folder, so remove_orphans deletes it if this process dies.
        old = tmp.with_name(f"{tmp.name}-replaced")
        try:
            model, stats = build(tmp)
            record = {"model": model_to_dict(model, tmp), "stats": stats}
            (tmp / MODEL_FILE).write_text(json.dumps(record, indent=1))
            # mkdtemp makes the folder 0700; a finished entry is readable like any file.
            os.chmod(tmp, 0o755)
            final = self.entry(object_id, key)
            if replace and final.exists():
                os.replace(final, old)
            try:
                os.replace(tmp, final)
            except OSError:  # another process finished the same entry first: keep theirs
                if not (final / MODEL_FILE).is_file():
                    if old.exists():  # the swap failed: put the replaced entry back
                        os.replace(old, final)
                    raise
        finally:
            for leftover in (tmp, old):
                if leftover.exists():
                    shutil.rmtree(leftover, ignore_errors=True)
        loaded = self.load(object_id, key)
        assert loaded is not None
        return loaded

    def remove_orphans(self) -> None:
        """Delete temporary folders of builds whose process died (killed mid-build)."""
        for tmp in self.root.glob(".tmp-*"):
            pid = tmp.name.split("-")[1]
            if pid.isdigit() and not _alive(int(pid)):
                shutil.rmtree(tmp, ignore_errors=True)

    def prune(self, object_id: str, keep_key: str) -> list[Path]:
        """Delete entries of ``object_id`` built with other inputs or parameters."""
        keep = self.entry(object_id, keep_key)
        stale = [p for p in self.entries() if p != keep and p.name.rsplit("-", 1)[0] == object_id]
        for path in stale:
            shutil.rmtree(path, ignore_errors=True)
        return stale

    def entries(self) -> list[Path]:
        """Complete entries (temporary folders excluded)."""
        if not self.root.is_dir():
            return []
        return sorted(p for p in self.root.iterdir() if p.is_dir() and not p.name.startswith("."))


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def _relative(path: Path | None, base: Path) -> str | None:
    return None if path is None else str(Path(path).relative_to(base))


def model_to_dict(model: ObjectModel, base: Path) -> dict[str, Any]:
    """JSON-ready dict; asset paths are stored relative to the entry folder ``base``."""
    raw = asdict(model)
    raw["visual"]["mesh_file"] = _relative(model.visual.mesh_file, base)
    raw["visual"]["texture_file"] = _relative(model.visual.texture_file, base)
    for geom, out in zip(model.collision, raw["collision"], strict=True):
        out["mesh_file"] = _relative(geom.mesh_file, base)
    return raw


def model_from_dict(raw: dict[str, Any], base: Path) -> ObjectModel:
    def path(value: str | None) -> Path | None:
        return None if value is None else base / value

    visual = raw["visual"]
    return ObjectModel(
        id=raw["id"],
        name=raw["name"],
        category=raw["category"],
        colors=tuple(raw["colors"]),
        collision=tuple(
            CollisionGeom(
                type=g["type"],
                size=tuple(g["size"]),
                pos=tuple(g["pos"]),
                quat=tuple(g["quat"]),
                mesh_file=path(g["mesh_file"]),
                volume=g["volume"],
            )
            for g in raw["collision"]
        ),
        resting_poses=tuple(
            RestingPose(
                quat=tuple(p["quat"]),
                height=p["height"],
                probability=p["probability"],
                grasps=tuple(
                    GraspLabel(
                        center=tuple(g["center"]),
                        axis=tuple(g["axis"]),
                        opening=g["opening"],
                        jaw_height=g["jaw_height"],
                        quality=g["quality"],
                    )
                    for g in p["grasps"]
                ),
            )
            for p in raw["resting_poses"]
        ),
        mass=raw["mass"],
        visual=VisualSpec(
            rgba=tuple(visual["rgba"]),
            mesh_file=path(visual["mesh_file"]),
            texture_file=path(visual["texture_file"]),
        ),
        synonyms=tuple(raw["synonyms"]),
        friction=tuple(raw["friction"]),
        extent=tuple(raw["extent"]),
        source=raw["source"],
    )
