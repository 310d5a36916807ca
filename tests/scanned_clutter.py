"""Real cluttered scenes of seen scanned objects, all in ``test_seen``, made by make_dataset
(for the tests that need the env's own scenes, instructions and instance masks)."""

from __future__ import annotations

import warnings
from pathlib import Path


def make_scanned_clutter(out: Path, samples: int, size: int, seed: int) -> Path:
    from benchmarks.make_dataset import MakeDatasetArgs, make_dataset

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a size other than the reference loader's 416
        make_dataset(
            MakeDatasetArgs(
                out=out, samples=samples, size=size, object_set="scanned", layout="packed",
                single_fraction=0.0, test_seen_fraction=1.0, test_unseen_fraction=0.0, seed=seed,
            )
        )  # fmt: skip
    return out
