"""holdout_scenes: carve a validation set out of a training split, whole scenes at a time.

Choosing the best epoch on a test split leaks the test set into the model; a held-out part of
the training scenes does not. Whole scenes are held out because the samples of one scene
share its image, so splitting them would put the same picture on both sides.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lgrasp_env.datasets.grasp_anything_layout import parse_stem


def holdout_scenes(
    stems: Sequence[str], fraction: float, seed: int = 0
) -> tuple[list[str], list[str]]:
    """``(kept, held_out)`` sample stems: ``fraction`` of the scenes (at least one, never all),
    drawn with ``seed`` from the sorted scene ids, so the choice depends only on the split's
    scenes; both lists keep the input order."""
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"holdout fraction must be in (0, 1), got {fraction}")
    scenes = sorted({parse_stem(stem)[0] for stem in stems})
    if len(scenes) < 2:
        raise ValueError(
            f"cannot hold out scenes from a split with {len(scenes)} scene(s); "
            "pass a validation split instead (--val-split test_seen or a stem list)"
        )
    count = min(max(1, round(fraction * len(scenes))), len(scenes) - 1)
    order = np.random.default_rng(seed).permutation(len(scenes))
    held = {scenes[i] for i in order[:count]}
    kept = [s for s in stems if parse_stem(s)[0] not in held]
    return kept, [s for s in stems if parse_stem(s)[0] in held]
