"""The ``scanned`` object set: every object folder under a root, built (or cached) in parallel."""

from __future__ import annotations

import multiprocessing
import os
import warnings
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from lgrasp_env.exceptions import AssetError
from lgrasp_env.objects.object_model import ObjectModel
from lgrasp_env.objects.object_set import ObjectSet
from lgrasp_env.objects.scanned.asset_cache import AssetCache
from lgrasp_env.objects.scanned.mesh_loading import MESH_FILE
from lgrasp_env.objects.scanned.object_builder import BuildConfig, BuildReport, build_object
from lgrasp_env.objects.scanned.object_split import load_seen_ids
from lgrasp_env.paths import objects_root

STRICT_ENV = "LGRASP_STRICT_OBJECTS"


class BadObjectWarning(UserWarning):
    """A scanned object failed to build and was left out of the set."""


FETCH_HINT = (
    "get objects with `python -m lgrasp_env.objects.scanned.fetch --ids 003_cracker_box "
    "011_banana --root DIR` (official YCB google_16k archives) and set LGRASP_OBJECTS=DIR, "
    "or point LGRASP_OBJECTS at any folder of YCB-style object folders"
)


def resolve_root(root: str | os.PathLike[str] | None = None) -> Path:
    """The object root (argument, ``$LGRASP_OBJECTS`` or ``../shared/objects``), checked."""
    path = objects_root(root)
    if path is None:
        raise AssetError(f"no scanned-object root found; {FETCH_HINT}")
    if not path.is_dir():
        raise AssetError(f"scanned-object root {path} does not exist; {FETCH_HINT}")
    return path


def object_folders(root: Path) -> list[Path]:
    """Sub-folders holding a ``textured.obj``, sorted by id."""
    folders = sorted(p for p in root.iterdir() if p.is_dir() and (p / MESH_FILE).is_file())
    if not folders:
        raise AssetError(
            f"scanned-object root {root} has no folder with a {MESH_FILE}; {FETCH_HINT}"
        )
    return folders


def _build_one(args: tuple[Path, BuildConfig, Path, bool]) -> tuple[ObjectModel, BuildReport]:
    folder, config, cache_root, rebuild = args
    return build_object(folder, config, AssetCache(cache_root), rebuild)


def build_objects(
    folders: Sequence[Path],
    config: BuildConfig | None = None,
    cache: AssetCache | None = None,
    rebuild: bool = False,
    workers: int | None = None,
    progress: bool = True,
    on_error: Callable[[Path, Exception], None] | None = None,
) -> Iterator[tuple[ObjectModel, BuildReport]]:
    """Yield ``(model, report)`` per folder as each finishes; cache hits come first.

    A folder that fails to build raises, unless ``on_error(folder, error)`` is given: then
    it is called and that folder skipped, and the others still build."""
    config = config or BuildConfig()
    cache = cache or AssetCache()
    pending = []
    for folder in folders:
        hit = None if rebuild else _cached(folder, config, cache)
        if hit is not None:
            yield hit
        else:
            pending.append(folder)
    if not pending:
        return
    from tqdm import tqdm

    bar = tqdm(total=len(pending), desc="building objects", unit="obj", disable=not progress)
    workers = workers or min(len(pending), os.cpu_count() or 1)
    jobs = [(folder, config, cache.root, rebuild) for folder in pending]
    try:
        if workers <= 1:
            for job in jobs:
                try:
                    built = _build_one(job)
                except Exception as error:
                    if on_error is None:
                        raise
                    on_error(job[0], error)
                else:
                    yield built
                bar.update()
        else:
            # spawn, never fork: the caller may already run threads (tqdm's monitor, torch's
            # pool), and forked children deadlock inside coacd's native threaded code.
            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
                futures = {pool.submit(_build_one, job): job[0] for job in jobs}
                for future in as_completed(futures):
                    try:
                        built = future.result()
                    except Exception as error:
                        if on_error is None:
                            raise
                        on_error(futures[future], error)
                    else:
                        yield built
                    bar.update()
    finally:
        bar.close()


def _cached(folder: Path, config: BuildConfig, cache: AssetCache):
    from lgrasp_env.objects.scanned.object_builder import _report, cache_key

    hit = cache.load(folder.name, cache_key(folder, config))
    return None if hit is None else (hit[0], _report(folder.name, hit[1], cached=True))


def make_scanned_set(
    root: str | os.PathLike[str] | None = None,
    split_file: str | os.PathLike[str] | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    rebuild: bool = False,
    workers: int | None = None,
    progress: bool = True,
    config: BuildConfig | None = None,
    strict: bool | None = None,
) -> ObjectSet:
    """The ``scanned`` set: all objects under the root, ordered by id, with the seen split.

    An object that fails to build is skipped with a warning naming it and why, so one bad
    scan does not make the set unusable; ``strict`` (default: ``$LGRASP_STRICT_OBJECTS`` is
    1) raises instead."""
    if strict is None:
        strict = os.environ.get(STRICT_ENV, "") == "1"
    folders = object_folders(resolve_root(root))
    cache = AssetCache(Path(cache_dir) if cache_dir is not None else None)
    failed: dict[str, str] = {}

    def skip(folder: Path, error: Exception) -> None:
        failed[folder.name] = f"{type(error).__name__}: {error}"
        warnings.warn(
            f"skipping scanned object {folder.name} ({folder}): {failed[folder.name]} "
            f"(set {STRICT_ENV}=1 to make this an error)",
            BadObjectWarning,
            stacklevel=3,
        )

    built = {
        model.id: model
        for model, _ in build_objects(
            folders, config, cache, rebuild, workers, progress, None if strict else skip
        )
    }
    if not built:
        raise AssetError(f"no scanned object under {folders[0].parent} could be built: {failed}")
    objects = tuple(built[folder.name] for folder in folders if folder.name in built)
    return ObjectSet(name="scanned", objects=objects, seen_ids=load_seen_ids(split_file))
