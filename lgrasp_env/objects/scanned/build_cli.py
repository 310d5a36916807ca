"""Build every scanned object under a root: ``python -m lgrasp_env.objects.scanned.build_cli``."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from lgrasp_env.objects.scanned.asset_cache import AssetCache
from lgrasp_env.objects.scanned.object_builder import BuildConfig, cache_key
from lgrasp_env.objects.scanned.scanned_set import build_objects, object_folders, resolve_root


@dataclass(frozen=True)
class Args:
    """Build MuJoCo-ready assets and validated grasp labels for a folder of scanned objects."""

    root: Path | None = None
    """Object root (default: $LGRASP_OBJECTS or ../shared/objects)."""
    cache_dir: Path | None = None
    """Cache folder (default: $LGRASP_CACHE/scanned or ~/.cache/lgrasp_env/scanned)."""
    workers: int = 2
    """Objects built in parallel."""
    rebuild: bool = False
    """Ignore cached entries and build again."""
    prune: bool = True
    """Delete superseded cache entries (older inputs or parameters) of the built objects."""
    only: tuple[str, ...] = ()
    """Build only these object ids."""
    strict: bool = False
    """Stop at the first object that fails to build (default: report it, build the rest,
    exit with status 1)."""
    build: BuildConfig = field(default_factory=BuildConfig)
    """Pipeline parameters."""


def main(args: Args) -> None:
    folders = object_folders(resolve_root(args.root))
    if args.only:
        folders = [f for f in folders if f.name in args.only]
    cache = AssetCache(args.cache_dir)
    start = time.perf_counter()
    rows = []
    failed: dict[str, str] = {}

    def report_failure(folder: Path, error: Exception) -> None:
        failed[folder.name] = f"{type(error).__name__}: {error}"
        print(f"{folder.name:28s} FAILED: {failed[folder.name]}", file=sys.stderr, flush=True)

    for model, report in build_objects(
        folders,
        args.build,
        cache,
        args.rebuild,
        args.workers,
        progress=True,
        on_error=None if args.strict else report_failure,
    ):
        rows.append(report)
        print(
            f"{report.object_id:28s} hulls {report.hulls:2d}  build {report.seconds:6.1f} s  "
            f"poses {report.poses}  grasps {report.validated:3d}/{report.sampled:3d} "
            f"({report.ratio:4.0%})  {'cached' if report.cached else 'built'}"
            f"{'' if model.graspable else '  [clutter only]'}",
            flush=True,
        )
    total = time.perf_counter() - start
    cached = sum(r.cached for r in rows)
    graspable = sum(r.validated > 0 for r in rows)
    print(
        f"{len(rows)} objects ({cached} from cache, {graspable} graspable) in {total:.2f} s; "
        f"cache: {cache.root}"
    )
    if args.prune:
        for folder in folders:
            if folder.name in failed:
                continue  # keep its last good entry
            for path in cache.prune(folder.name, cache_key(folder, args.build)):
                print(f"removed superseded {path.name}")
    if failed:
        print(
            f"{len(failed)} object(s) failed to build: {', '.join(sorted(failed))}",
            file=sys.stderr,
        )
        raise SystemExit(1)


if __name__ == "__main__":
    import tyro

    main(tyro.cli(Args, prog="python -m lgrasp_env.objects.scanned.build_cli"))
