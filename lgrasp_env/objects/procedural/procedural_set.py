"""The ``procedural`` object set: a pool of generated household objects, built lazily.

``make_procedural_set(pool_size=1000, seed=0)`` costs ~0.1 ms per object: it draws specs
only. The set's ``materialize`` hook builds an object (or loads it from the cache) when an
episode first uses it, so an env with 10,000 objects builds only what it draws.
``build_objects`` builds many in parallel processes with a progress bar (resumable: the
cache is the record of what is done).
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from functools import partial
from pathlib import Path
from typing import Any

from lgrasp_env.objects.object_model import ObjectModel
from lgrasp_env.objects.object_set import ObjectSet
from lgrasp_env.objects.procedural.object_build import (
    ProceduralBuildConfig,
    build_object,
    procedural_cache,
)
from lgrasp_env.objects.procedural.object_spec import draw_spec, parse_object_id, unbuilt_model

DEFAULT_POOL_SIZE = 1000
UNSEEN_EVERY = 5  # index k is unseen when k % 5 == 4: a fifth of the pool, spread evenly
MAX_POOL_SIZE = 1_000_000


def is_seen_index(index: int) -> bool:
    return index % UNSEEN_EVERY != UNSEEN_EVERY - 1


def materialize_object(
    obj: ObjectModel, cache_root: str | None = None, config: ProceduralBuildConfig | None = None
) -> ObjectModel:
    """The built version of a procedural set's unbuilt object (a pure function of its id)."""
    seed, index = parse_object_id(obj.id)
    cache = procedural_cache(Path(cache_root) if cache_root else None)
    return build_object(draw_spec(seed, index), config, cache)[0]


def make_procedural_set(
    pool_size: int = DEFAULT_POOL_SIZE,
    seed: int = 0,
    cache_dir: str | os.PathLike[str] | None = None,
    root: str | os.PathLike[str] | None = None,
) -> ObjectSet:
    """Objects ``0 .. pool_size-1`` of the set seeded ``seed``; every fifth index unseen."""
    if root is not None:
        raise ValueError("object_root does not apply to the procedural set (it reads no files)")
    if (
        isinstance(pool_size, bool)
        or not isinstance(pool_size, int)
        or not 1 <= pool_size <= MAX_POOL_SIZE
    ):
        raise ValueError(f"pool_size must be an integer in [1, {MAX_POOL_SIZE}], got {pool_size!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    objects = tuple(unbuilt_model(draw_spec(seed, k)) for k in range(pool_size))
    seen = frozenset(o.id for k, o in enumerate(objects) if is_seen_index(k))
    cache_root = None if cache_dir is None else str(cache_dir)
    return ObjectSet(
        "procedural", objects, seen, materialize=partial(materialize_object, cache_root=cache_root)
    )


def _build_index(job: tuple[int, int, str | None]) -> dict[str, Any]:
    seed, index, cache_root = job
    spec = draw_spec(seed, index)
    cache = procedural_cache(Path(cache_root) if cache_root else None)
    model, stats = build_object(spec, None, cache)
    return {"id": model.id, "category": spec.shape.category, "graspable": model.graspable, **stats}


def build_objects(
    indices: Sequence[int],
    seed: int = 0,
    cache_dir: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    progress: bool = True,
) -> Iterator[dict[str, Any]]:
    """Build (or load) objects ``indices`` of the set; yields one stats record per object."""
    from tqdm import tqdm

    cache_root = None if cache_dir is None else str(cache_dir)
    jobs = [(seed, int(k), cache_root) for k in indices]
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    with tqdm(
        total=len(jobs), desc="building procedural objects", unit="obj", disable=not progress
    ) as bar:
        if workers <= 1:
            for job in jobs:
                yield _build_index(job)
                bar.update()
            return
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for future in as_completed([pool.submit(_build_index, job) for job in jobs]):
                yield future.result()
                bar.update()
