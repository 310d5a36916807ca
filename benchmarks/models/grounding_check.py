"""Does a grasp model follow the instruction? Grounding apart from grasp quality:

    python -m benchmarks.models.grounding_check --data DIR [--models graspmamba ggcnn ...]

On the test splits' scenes that name two or more objects (cluttered scenes), every sample's
top-1 grasp centre is looked up in the scene's instance mask. Each sample is paired with the
next named object of its scene (cyclically), whose sample asks for another object in the same
image. Reported per split, as shares of the samples:

- ``on target``: the centre lies on the named object (grounded, whatever the grasp's
  quality); ``on another`` and ``on nothing`` (table or an unlisted object) are the rest;
- ``same pick``: the partner's instruction lands on the same object as this one's (the
  instruction changed, the pick did not: a text-blind model scores 1 wherever it hits an
  object, a grounded one 0);
- ``chance``: the mean of 1 / (listed objects in view), what a text-blind pick of a random
  object would score on ``on target``;
- ``alone: on the object``: on the samples whose scene's mask holds one listed object (no
  grounding needed), the share whose centre lies on it: whether the model finds the object;
- ``by expression``: ``on target`` apart by what the instruction names the object by (its
  name or a synonym, its category, a colour with the category or the name, a relation;
  ``policies.data.instruction_resampling``): a category word or a colour also describes an
  object never trained on, a name does not.

A low ``on target`` with a low ``same pick`` is a model that reads the instruction but
cannot place it; a high ``same pick`` is one that ignores it. A high ``on nothing`` with a low
``alone`` is one that does not find objects; with a high ``alone``, one whose map peaks beside
the objects when it cannot place the name. The dataset needs instance masks (``make_dataset`` writes them;
``benchmarks.add_instance_masks`` adds them). The top-1 grasp uses the policy's best-pixel
fallback, so every sample has a centre, read at the quality peak as the rectangle metric
reads it. Prints a Markdown table and writes ``--out`` (JSON).
"""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import tyro

SHARES = ("on_target", "on_other", "on_nothing", "same_pick", "chance")


@dataclass(frozen=True)
class GroundingConfig:
    data: Path
    """Dataset root in the Grasp-Anything layout, with instance masks."""
    models: tuple[str, ...] = ("graspmamba", "graspmamba-nofusion", "grconvnet", "ggcnn")
    """Registered learned-policy names or checkpoint paths (map models: the ones that decode
    four grasp maps)."""
    splits: tuple[str, ...] = ("test_seen", "test_unseen")
    """Splits to check."""
    max_samples: int | None = None
    """Check only the first N samples of each split that have a partner, and the first N views
    of a single object (None: all)."""
    batch_size: int = 16
    """Inference batch size."""
    threads: int = 2
    """torch CPU threads."""
    out: Path | None = None
    """JSON file for the results."""

    def __post_init__(self) -> None:
        for name in ("batch_size", "threads", "max_samples"):
            value = getattr(self, name)
            if value is None and name == "max_samples":
                continue
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if not self.models or not self.splits:
            raise ValueError("models and splits must each name at least one")


def scene_partners(stems: list[str]) -> list[tuple[int, int]]:
    """(sample, partner) index pairs: in every scene with two or more samples, each sample is
    paired with the next one of its scene (cyclically, in split order)."""
    from lgrasp_env.datasets import parse_stem

    by_scene: dict[str, list[int]] = defaultdict(list)
    for index, stem in enumerate(stems):
        by_scene[parse_stem(stem)[0]].append(index)
    pairs = []
    for members in by_scene.values():
        if len(members) >= 2:
            pairs += [(m, members[(k + 1) % len(members)]) for k, m in enumerate(members)]
    return sorted(pairs)


def label_at(labels: Any, x: float, y: float) -> int:
    """The instance label under continuous pixel (x, y): pixel (r, c) covers [c, c+1) x [r, r+1);
    a point off the image reads the nearest edge pixel."""
    height, width = labels.shape[-2:]
    row = min(max(int(y), 0), height - 1)
    col = min(max(int(x), 0), width - 1)
    return int(labels[row, col])


def _objects_in_mask(data: Path, scene_id: str) -> int:
    """Listed objects in a scene's stored instance mask (before any resizing)."""
    import numpy as np

    from lgrasp_env.datasets import read_instance_mask

    labels = read_instance_mask(data, scene_id)
    return int(np.unique(labels[labels > 0]).size)


def check_split(
    policy: Any, data: Path, split: str, cfg: GroundingConfig, label: str = ""
) -> dict[str, float]:
    """The grounding shares of one model on one split (see the module docstring)."""
    import numpy as np
    import torch
    from tqdm import tqdm

    from lgrasp_env.cli_errors import ConfigError
    from lgrasp_env.datasets import parse_stem
    from policies.data import GraspAnythingDataset
    from policies.data.instruction_resampling import InstructionResampler
    from policies.models.grasp_decoding import decode_output

    dataset = GraspAnythingDataset(
        data, split, policy.image_size, False, policy.use_depth, masks=True
    )
    pairs = scene_partners(dataset.stems)
    paired = {index for pair in pairs for index in pair}
    # The control: samples whose scene mask holds one listed object (no grounding needed).
    alone = [
        index
        for index in range(len(dataset.stems))
        if index not in paired and _objects_in_mask(data, parse_stem(dataset.stems[index])[0]) == 1
    ]
    if cfg.max_samples is not None:
        pairs, alone = pairs[: cfg.max_samples], alone[: cfg.max_samples]
    if not pairs and not alone:
        raise ConfigError(
            f"split {split!r} of {data} has no scene naming two or more objects and no view of "
            "a single listed object"
        )
    needed = sorted({index for pair in pairs for index in pair} | set(alone))
    # The model's maps read at the peak, as the rectangle metric reads them (the simulator's
    # aim table, summary.md, is where the policy's own reading is checked).
    at_peak = replace(policy.fallback, centre="peak")
    hit: dict[int, int] = {}  # sample -> the label under its top-1 centre
    in_view: dict[int, int] = {}  # sample -> listed objects in its view
    for start in tqdm(
        range(0, len(needed), cfg.batch_size), desc=f"{label or policy.name} {split}"
    ):
        chunk = needed[start : start + cfg.batch_size]
        items = [dataset[i] for i in chunk]
        images = torch.stack([item["image"] for item in items]).to(policy.device)
        text = policy.text_encoder.encode([item["instruction"] for item in items])
        with torch.no_grad():
            maps = policy.model(images, text.to(policy.device))
        grasps = decode_output(policy.model, maps, 1, at_peak)
        for index, item, best in zip(chunk, items, grasps, strict=True):
            labels = item["instance_labels"].numpy()
            hit[index] = label_at(labels, best[0].x, best[0].y)
            in_view[index] = int(np.unique(labels[labels > 0]).size)
    on_object = sum(hit[i] == parse_stem(dataset.stems[i])[1] + 1 for i in alone)
    alone_share = {
        "alone_on_object": on_object / len(alone) if alone else None,
        "alone_n": len(alone),
    }
    if not pairs:
        return {**dict.fromkeys(SHARES), "n": 0, **alone_share}
    counts: dict[str, float] = dict.fromkeys(SHARES, 0.0)
    kinds = InstructionResampler(data, 0.0)
    by_kind: dict[str, list[int]] = defaultdict(list)
    for i, j in pairs:
        target = parse_stem(dataset.stems[i])[1] + 1  # labels: k + 1 is the scene's object k
        counts["on_target"] += hit[i] == target
        kind = kinds.kind(dataset.stems[i], dataset.instruction(i))
        by_kind[kind].append(int(hit[i] == target))
        counts["on_other"] += hit[i] not in (0, target)
        counts["on_nothing"] += hit[i] == 0
        counts["same_pick"] += hit[i] != 0 and hit[i] == hit[j]
        counts["chance"] += 1.0 / max(in_view[i], 1)
    n = len(pairs)
    by_expression = {
        kind: {"on_target": sum(hits) / len(hits), "n": len(hits)}
        for kind, hits in sorted(by_kind.items())
    }
    shares = {key: value / n for key, value in counts.items()}
    return {**shares, "n": n, **alone_share, "by_expression": by_expression}


def check(cfg: GroundingConfig) -> list[dict[str, Any]]:
    import torch

    from benchmarks.score_models import model_checkpoint
    from lgrasp_env.cli_errors import ConfigError
    from policies.checkpoint_file import read_checkpoint
    from policies.learned_policy import LearnedGraspPolicy
    from policies.text_encoders import build_text_encoder

    # Every checkpoint is read before the first model runs: a wrong one fails the command at
    # once, not after the models before it have been checked.
    checkpoints = {model: model_checkpoint(model) for model in cfg.models}
    headers = {model: read_checkpoint(path) for model, path in checkpoints.items()}
    generative = [model for model, ckpt in headers.items() if ckpt["model"] in ("lgd", "llgd")]
    if generative:
        raise ConfigError(
            f"{', '.join(generative)}: generative (a sampled grasp, no maps); grounding_check "
            "reads map models"
        )
    _check_data(cfg)
    torch.set_num_threads(cfg.threads)
    encoders: dict[tuple[str, str | None], Any] = {}
    results = []
    for model, path in checkpoints.items():
        ckpt = headers.pop(model)
        key = (ckpt["text_encoder"], ckpt.get("text_encoder_path"))
        if key not in encoders:
            encoders[key] = build_text_encoder(*key, "cpu")
        policy = LearnedGraspPolicy.from_checkpoint(path, "cpu", encoders[key])
        row: dict[str, Any] = {"model": model, "checkpoint": str(path)}
        for split in cfg.splits:
            row[split] = check_split(policy, cfg.data, split, cfg, model)
        results.append(row)
    return results


def _check_data(cfg: GroundingConfig) -> None:
    """The dataset, its splits and its instance masks exist (checked before any model runs)."""
    from lgrasp_env.cli_errors import ConfigError
    from lgrasp_env.datasets import read_split
    from policies.data.instance_mask_targets import check_instance_masks

    if not cfg.data.is_dir():
        raise ConfigError(f"--data {cfg.data}: no such dataset folder")
    try:
        check_instance_masks(cfg.data)
        for split in cfg.splits:
            read_split(cfg.data, split)
    except FileNotFoundError as error:
        raise ConfigError(str(error)) from error


def markdown(results: list[dict[str, Any]], splits: tuple[str, ...]) -> str:
    lines = [
        "| model | split | on target | on another | on nothing | same pick | chance | n "
        "| alone: on the object | n |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in results:
        for split in splits:
            s = row[split]
            shares = " | ".join(_share(s[key]) for key in (*SHARES, "n", "alone_on_object"))
            lines.append(f"| {row['model']} | {split} | {shares} | {s['alone_n']} |")
    return "\n".join(lines)


def markdown_by_expression(results: list[dict[str, Any]], splits: tuple[str, ...]) -> str:
    """``on target`` by what the instruction names the object by (share and n per kind)."""
    from policies.data.instruction_resampling import EXPRESSION_KINDS

    header = " | ".join(EXPRESSION_KINDS)
    lines = [f"| model | split | {header} |", "|---|---|" + "---|" * len(EXPRESSION_KINDS)]
    for row in results:
        for split in splits:
            kinds = row[split].get("by_expression") or {}
            cells = [
                f"{_share(kinds[k]['on_target'])} ({kinds[k]['n']})" if k in kinds else "—"
                for k in EXPRESSION_KINDS
            ]
            lines.append(f"| {row['model']} | {split} | {' | '.join(cells)} |")
    return "\n".join(lines)


def _share(value: float | int | None) -> str:
    if value is None:
        return "—"
    return str(value) if isinstance(value, int) else f"{value:.3f}"


def main() -> None:
    from lgrasp_env.cli_errors import exit_on_config_error

    cfg = tyro.cli(GroundingConfig)
    with exit_on_config_error("grounding_check"):
        results = check(cfg)
    print(markdown(results, cfg.splits))
    print("\nOn target by what the instruction names the object by (n):\n")
    print(markdown_by_expression(results, cfg.splits))
    if cfg.out is not None:
        cfg.out.parent.mkdir(parents=True, exist_ok=True)
        cfg.out.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
