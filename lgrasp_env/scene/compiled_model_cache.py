"""Small compiled models kept on disk as MuJoCo binaries, keyed by their source file's content.

The renderer of a shared model uploads each deferred visual mesh and texture from a throwaway
model that holds it at the right index (``deferred_meshes``, ``deferred_textures``). Compiling
those costs what parsing a 16k-vertex OBJ or decoding a 1024² PNG costs: 1.5 s of CPU for the
scanned set, at every env's first reset, in every process. A binary (``mj_saveModel``) loads
in about a millisecond and holds exactly the compiled arrays, so what reaches GL is
bit-identical to a fresh compile.

The cache is an optimisation only: a file that cannot be read is rebuilt, and a folder that
cannot be written leaves the compiled model uncached.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path

import numpy as np

# Bump when what a cached model holds changes (a different placeholder, a different loader).
CACHE_FORMAT = 1


def file_digest(path: Path) -> str:
    """A content digest of ``path`` (24 hex digits), hashed once per file version."""
    stat = Path(path).stat()
    return _digest_of(str(path), stat.st_size, stat.st_mtime_ns)


@lru_cache(maxsize=4096)
def _digest_of(path: str, size: int, mtime_ns: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:24]


def binary_path(folder: str, stem: str) -> Path:
    """``LGRASP_CACHE/<folder>/<stem>-v<CACHE_FORMAT>-mujoco<version>.mjb`` (MuJoCo's binary
    format changes between versions, so each version keeps its own files; a bump of
    ``CACHE_FORMAT`` retires every file of this module at once)."""
    import mujoco

    from lgrasp_env.paths import cache_dir

    return cache_dir() / folder / f"{stem}-v{CACHE_FORMAT}-mujoco{mujoco.__version__}.mjb"


def cached_model(path: Path, build: Callable[[], object]):
    """The ``mujoco.MjModel`` saved at ``path``, else ``build()``'s, saved there for next time."""
    import mujoco

    from lgrasp_env.mujoco_warnings import route_mujoco_warnings

    route_mujoco_warnings()  # a damaged file's warning: to logging, not ./MUJOCO_LOG.TXT
    if path.is_file():
        try:
            return mujoco.MjModel.from_binary_path(str(path))
        except Exception:  # a damaged or foreign file: rebuild it below
            path.unlink(missing_ok=True)
    model = build()
    # Saved to memory first: MuJoCo only warns (on stdout) when it cannot write a file.
    buffer = np.empty(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    partial = path.with_name(f"{path.stem}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        partial.write_bytes(buffer.tobytes())
        partial.replace(path)  # atomic: concurrent workers never read half a file
    except OSError:
        with contextlib.suppress(OSError):
            partial.unlink()
    return model
