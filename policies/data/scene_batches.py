"""Scene batches: a training order that keeps each scene's samples together, and a collate
that gives each distinct view (scene + augmentation) one image in the batch.

A cluttered scene has one sample per named object (3.3 a scene in the household data), all
of the same image. A model whose image encoder does not read the text (GraspMamba: text
joins after the backbone) then runs that encoder once per view and indexes its features per
sample (``image_index``): the same features and the same gradients, at a fraction of the
encoder's cost. The batch's BatchNorm statistics are taken over distinct views, not over
copies of one.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from typing import Any

from policies.data.grasp_anything_dataset import collate_grasp_samples


def scene_grouped_order(stems: Sequence[str], seed: int, epoch: int) -> list[int]:
    """A permutation of ``range(len(stems))``: scenes in a random order, each scene's samples
    contiguous and shuffled; a pure function of (stems, seed, epoch)."""
    import torch

    from lgrasp_env.datasets import parse_stem

    by_scene: dict[str, list[int]] = defaultdict(list)
    for index, stem in enumerate(stems):
        by_scene[parse_stem(stem)[0]].append(index)
    scenes = list(by_scene.values())
    generator = torch.Generator().manual_seed(seed * 100_003 + epoch)
    order: list[int] = []
    for s in torch.randperm(len(scenes), generator=generator).tolist():
        members = scenes[s]
        order += [members[i] for i in torch.randperm(len(members), generator=generator).tolist()]
    return order


def collate_shared_views(samples: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``collate_grasp_samples`` with ``image`` holding each distinct ``view`` once, in order of
    first appearance, and ``image_index`` (B,) the view of each sample: ``image[image_index]``
    is the per-sample stack."""
    import torch

    first: dict[str, int] = {}
    views = [first.setdefault(s["view"], len(first)) for s in samples]
    unique = [samples[views.index(v)] for v in range(len(first))]
    batch = collate_grasp_samples(samples, images=False)
    batch["image"] = torch.stack([s["image"] for s in unique])
    batch["image_index"] = torch.tensor(views, dtype=torch.long)
    batch["view"] = [s["view"] for s in samples]
    return batch
