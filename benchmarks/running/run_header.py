"""The run header ``DIR/run.json``: what produced these results, so they can be re-run.

Records package versions, the git commit (and whether the tree was dirty), a content hash
of the object set (so a changed mesh or mass changes the hash), the machine and the exact
command line.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

from lgrasp_env.paths import PROJECT_ROOT

PACKAGES = ("lgrasp-env", "numpy", "mujoco", "mink", "gymnasium", "torch", "ray", "pyzmq", "scipy")


def package_versions() -> dict[str, str | None]:
    """Installed versions (None when absent), read from metadata without importing."""
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    import lgrasp_env

    versions["lgrasp_env (source)"] = lgrasp_env.__version__
    return versions


def git_state(root: Path = PROJECT_ROOT) -> dict[str, Any]:
    """Commit hash and dirty flag of the checkout, or Nones outside a git repository."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": bool(status.strip())}


def _file_digest(path: Path, cache: dict[Path, str]) -> str:
    if path not in cache:
        h = hashlib.sha256()
        with path.open("rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        cache[path] = h.hexdigest()
    return cache[path]


def object_manifest_hash(object_set: str, object_split: str) -> dict[str, Any]:
    """SHA-256 over every field of every object in the split, file contents included.

    File paths are replaced by their content hashes, so the hash is the same wherever the
    data lies and changes whenever the data changes.
    """
    from lgrasp_env.objects.object_set import load_object_set

    objects = load_object_set(object_set).select(object_split)
    cache: dict[Path, str] = {}

    def canonical(value: Any) -> Any:
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return {f.name: canonical(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, Path):
            return {"sha256": _file_digest(value, cache)} if value.is_file() else str(value.name)
        if isinstance(value, list | tuple):
            return [canonical(v) for v in value]
        if isinstance(value, frozenset | set):
            return sorted(canonical(v) for v in value)
        if isinstance(value, float):
            return repr(value)
        return value

    manifest = [canonical(obj) for obj in objects]
    digest = hashlib.sha256(json.dumps(manifest, sort_keys=True).encode()).hexdigest()
    return {"sha256": digest, "objects": len(objects), "ids": [o.id for o in objects]}


def machine() -> dict[str, Any]:
    return {
        "node": platform.node(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "mujoco_gl": os.environ.get("MUJOCO_GL"),
    }


def build_header(config: dict[str, Any], object_sets: list[tuple[str, str]]) -> dict[str, Any]:
    """The full header for a run of ``config`` over the given (object set, split) pairs."""
    manifests: dict[str, Any] = {}
    for object_set, split in object_sets:
        try:
            manifests[f"{object_set}/{split}"] = object_manifest_hash(object_set, split)
        except Exception as error:  # noqa: BLE001  (a header must not stop a run)
            manifests[f"{object_set}/{split}"] = {"error": f"{type(error).__name__}: {error}"}
    return {
        "command": [sys.executable, *sys.argv],
        "cwd": os.getcwd(),
        "config": config,
        "versions": package_versions(),
        "git": git_state(),
        "object_manifest": manifests,
        "machine": machine(),
    }
