"""Check that two runs agree episode by episode (timings aside): the reproducibility check.

    python -m benchmarks.compare_runs runs/serial runs/workers2 [--subset]

Exit status 0 when every shared episode has identical outcome fields and (without
``--subset``) both runs hold the same episodes; otherwise the differing episodes are listed.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tyro

from benchmarks.running.results_store import (
    EPISODES_FILE,
    differing_fields,
    read_records,
    record_key,
)

IGNORED_FIELDS = ("timings",)  # wall-clock measurements differ between any two runs
# Fields records from before the evaluation variants lack: they read as these values.
VARIANT_DEFAULTS = {"variant": "nominal", "verdict_mode": "standard"}


def _load(run: Path) -> dict[tuple, dict[str, Any]]:
    path = run / EPISODES_FILE if run.is_dir() else run
    records = {}
    for record in read_records(path):
        for name in IGNORED_FIELDS:
            record.pop(name, None)
        for name, value in VARIANT_DEFAULTS.items():
            record.setdefault(name, value)
        records[record_key(record)] = record
    return records


def _label(key: tuple) -> str:
    """A nominal, one-attempt, standard-verdict episode by its first five fields."""
    return str(key[:5]) if key[5:] == ("nominal", 1, "standard") else str(key)


def compare(a: Path, b: Path, subset: bool = False) -> list[str]:
    """Human-readable differences between runs ``a`` and ``b`` (empty: they agree)."""
    left, right = _load(a), _load(b)
    problems = []
    if not subset:
        problems += [f"only in {a}: {_label(k)}" for k in sorted(set(left) - set(right))]
        problems += [f"only in {b}: {_label(k)}" for k in sorted(set(right) - set(left))]
    for key in sorted(set(left) & set(right)):
        fields = differing_fields(left[key], right[key], IGNORED_FIELDS)
        if fields:
            problems.append(f"{_label(key)}: differs in {', '.join(fields)}")
    return problems


@dataclass(frozen=True)
class CompareArgs:
    """Compare two benchmark output folders (or episodes.jsonl files), ignoring timings."""

    a: tyro.conf.Positional[Path]
    """First run folder."""
    b: tyro.conf.Positional[Path]
    """Second run folder."""
    subset: bool = False
    """Compare only the episodes both runs hold (e.g. a 20-episode run against a 100-episode one)."""


def main() -> None:
    args = tyro.cli(CompareArgs, prog="python -m benchmarks.compare_runs")
    problems = compare(args.a, args.b, args.subset)
    shared = len(set(_load(args.a)) & set(_load(args.b)))
    if problems:
        print("\n".join(problems[:50]))
        print(f"{len(problems)} difference(s); {shared} shared episodes")
        sys.exit(1)
    print(f"identical: {shared} shared episodes agree in every field but timings")


if __name__ == "__main__":
    main()
