"""Build procedural objects ahead of use: ``python -m lgrasp_env.objects.procedural.build_cli``.

``--count 1000 --workers 2`` builds objects 0..999 of the set (processes, progress bar);
rerunning resumes, since built objects are cache hits. Prints the build-time and
validation summary the README quotes.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class BuildArgs:
    count: int = 1000
    """Build objects 0 .. count-1."""
    start: int = 0
    """First index."""
    seed: int = 0
    """Set seed."""
    workers: int = 2
    """Parallel processes."""
    cache_dir: Path | None = None
    """Cache root (default: ``$LGRASP_CACHE/procedural``)."""


def main(args: BuildArgs) -> dict:
    from lgrasp_env.objects.procedural.procedural_set import build_objects

    if args.count < 1 or args.start < 0:
        raise ValueError(f"count must be >= 1 and start >= 0, got {args.count} and {args.start}")
    started = time.perf_counter()
    records = list(
        build_objects(
            range(args.start, args.start + args.count), args.seed, args.cache_dir, args.workers
        )
    )
    wall = time.perf_counter() - started
    built = [r for r in records if not r["cached"]]
    failed = Counter(r["category"] for r in records if not r["graspable"])
    summary = {
        "objects": len(records),
        "built": len(built),
        "cached": len(records) - len(built),
        "wall_s": round(wall, 1),
        "mean_build_s": round(sum(r["seconds"] for r in built) / len(built), 3) if built else None,
        "with_validated_grasp": round(sum(r["graspable"] for r in records) / len(records), 4),
        "no_grasp_by_category": dict(failed),
    }
    print(summary)
    return summary


if __name__ == "__main__":
    import tyro

    main(tyro.cli(BuildArgs))
