"""Rectangle metric of trained grasp models on a dataset's test splits: Seen, Unseen and H.

    python -m benchmarks.score_models --data data/lgrasp10k [--models graspmamba ggcnn ...]

A model is a registered policy name (its committed checkpoint) or a checkpoint path. Each
sample is scored top-1 as GR-ConvNet and Grasp-Anything do: the best decoded rectangle must
match one ground-truth rectangle (IoU > 0.25, angle within 30°); a sample with no peak above
the quality threshold counts as a miss. Images go through the training loader (no
augmentation) at the checkpoint's input size. H is the harmonic mean of Seen and Unseen.
Prints a Markdown table and writes ``--out`` (JSON) when given.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, replace
from pathlib import Path

import tyro

from policies.model_names import ALL_MODEL_NAMES


@dataclass(frozen=True)
class ScoreConfig:
    data: Path
    """Dataset root in the Grasp-Anything layout."""
    models: tuple[str, ...] = ALL_MODEL_NAMES
    """Registered learned-policy names or checkpoint paths (by default, the baselines not yet
    trained, i.e. without a committed checkpoint, are skipped with a note)."""
    splits: tuple[str, str] = ("test_seen", "test_unseen")
    """The seen and unseen test splits."""
    max_samples: int | None = None
    """Score only the first N samples of each split (None: all)."""
    batch_size: int = 16
    """Inference batch size."""
    threads: int = 2
    """torch CPU threads."""
    device: str = "cpu"
    """torch device."""
    out: Path | None = None
    """JSON file for the results."""


# Registered baselines that a default run scores once their checkpoints are committed.
OPTIONAL_BASELINES = ("cliport", "clip-fusion", "maskgrasp", "det-seg-refine")


def _named(cfg: ScoreConfig) -> tuple[str, ...]:
    """The models the user asked for by name (all of them unless --models was the default)."""
    default = ScoreConfig.__dataclass_fields__["models"].default
    return () if cfg.models == default else cfg.models


def harmonic_mean(seen: float, unseen: float) -> float:
    """H = 2·S·U / (S + U), 0 when both are 0."""
    return 0.0 if seen + unseen == 0 else 2.0 * seen * unseen / (seen + unseen)


def model_checkpoint(model: str) -> Path:
    """The checkpoint file of a registered learned policy, or ``model`` itself as a path."""
    import policies

    if model in policies.available_policies():
        path = policies.checkpoint_path(model)
        if path is None:
            raise ValueError(f"{model!r} is not a learned policy; it has no checkpoint to score")
        return path
    return Path(model)


def score_split(policy, data: Path, split: str, cfg: ScoreConfig) -> dict[str, float]:
    """Top-1 accuracy of ``policy``'s network on one split."""
    import torch
    from torch.utils.data import DataLoader, Subset
    from tqdm import tqdm

    from lgrasp_env.metrics.rectangle_metric import rectangle_match
    from policies.data import GraspAnythingDataset, collate_grasp_samples
    from policies.models.grasp_decoding import decode_output, grasp_to_rectangle

    dataset = GraspAnythingDataset(data, split, policy.image_size, False, policy.use_depth)
    if len(dataset) == 0:
        raise ValueError(f"split {split!r} of {data} has no samples to score (see --splits)")
    if cfg.max_samples is not None:
        dataset = Subset(dataset, range(min(cfg.max_samples, len(dataset))))  # type: ignore[assignment]
    loader = DataLoader(dataset, cfg.batch_size, collate_fn=collate_grasp_samples)
    if getattr(policy.model, "generative", False):
        return _score_generative(policy, loader, split)
    # The policy's strict decoding (peaks above threshold) and its best-pixel fallback, read
    # at the quality peak as GR-ConvNet's metric code does (policies act at the region centre).
    strict, fallback = (replace(d, centre="peak") for d in (policy.decode, policy.fallback))
    hits, hits_pixel, hits_fallback, total = 0, 0, 0, 0
    for batch in tqdm(loader, desc=f"{policy.name} {split}", leave=False):
        with torch.no_grad():
            text = policy.text_encoder.encode(batch["instruction"]).to(policy.device)
            maps = policy.model(batch["image"].to(policy.device), text)
        strict_grasps = decode_output(policy.model, maps, 1, strict)
        fallback_grasps = decode_output(policy.model, maps, 1, fallback)
        for ours, best, gts in zip(strict_grasps, fallback_grasps, batch["grasps"], strict=True):
            gts = gts.numpy()
            if ours:
                rect = grasp_to_rectangle(ours[0])
                hits += int(rectangle_match(rect, gts))
                # GR-ConvNet's reference code rasterises the rectangles (integer pixels).
                hits_pixel += int(rectangle_match(rect, gts, method="pixel"))
            hits_fallback += int(rectangle_match(grasp_to_rectangle(best[0]), gts))
            total += 1
    return {
        "accuracy": hits / total,
        "accuracy_pixel": hits_pixel / total,
        "accuracy_with_fallback": hits_fallback / total,
        "n": total,
    }


def _score_generative(policy, loader, split: str) -> dict[str, float]:
    """``score_split`` for LGD / LLGD: the top-ranked sample, seeded by the sample's index in
    the split. A sampler always returns a grasp (there is no "no peak" miss), so the strict
    and fallback columns agree; ``confident`` is the share the policy would not widen."""
    import torch
    from tqdm import tqdm

    from lgrasp_env.metrics.rectangle_metric import rectangle_match
    from policies.models.grasp_decoding import grasp_to_rectangle
    from policies.models.lgd_validation import validation_seed

    hits, hits_pixel, sure_count, total = 0, 0, 0, 0
    for batch in tqdm(loader, desc=f"{policy.name} {split}", leave=False):
        seeds = [validation_seed(0, total + i) for i in range(len(batch["image"]))]
        with torch.no_grad():
            text = policy.text_encoder.encode(batch["instruction"]).to(policy.device)
            grasps, confident = policy.network_grasps(batch["image"], text, seeds, 1)
        for best, sure, gts in zip(grasps, confident, batch["grasps"], strict=True):
            rect, gts = grasp_to_rectangle(best[0]), gts.numpy()
            hits += int(rectangle_match(rect, gts))
            hits_pixel += int(rectangle_match(rect, gts, method="pixel"))
            sure_count += int(sure)
            total += 1
    return {
        "accuracy": hits / total,
        "accuracy_pixel": hits_pixel / total,
        "accuracy_with_fallback": hits / total,
        "confident": sure_count / total,
        "n": total,
    }


def score(cfg: ScoreConfig) -> list[dict]:
    import torch

    from policies.checkpoint_file import read_checkpoint
    from policies.learned_policy import LearnedGraspPolicy
    from policies.lgd_policy import LGDPolicy
    from policies.text_encoders import build_text_encoder

    torch.set_num_threads(cfg.threads)
    # One instance per (encoder, weights path): the models share it and its embedding cache.
    encoders: dict[tuple[str, str | None], object] = {}
    results = []
    for model in cfg.models:
        path = model_checkpoint(model)
        if model in OPTIONAL_BASELINES and not path.is_file() and model not in _named(cfg):
            print(f"score_models: skipping {model}: no committed checkpoint {path}")
            continue
        ckpt = read_checkpoint(path)
        key = (ckpt["text_encoder"], ckpt.get("text_encoder_path"))
        if key not in encoders:
            encoders[key] = build_text_encoder(*key, cfg.device)
        policy_class = LGDPolicy if ckpt["model"] in ("lgd", "llgd") else LearnedGraspPolicy
        policy = policy_class.from_checkpoint(path, cfg.device, encoders[key])
        started = time.perf_counter()
        seen, unseen = (score_split(policy, cfg.data, split, cfg) for split in cfg.splits)
        results.append(
            {
                "model": model,
                "checkpoint": str(path),
                "seen": seen["accuracy"],
                "unseen": unseen["accuracy"],
                "h": harmonic_mean(seen["accuracy"], unseen["accuracy"]),
                "seen_pixel": seen["accuracy_pixel"],
                "unseen_pixel": unseen["accuracy_pixel"],
                "h_pixel": harmonic_mean(seen["accuracy_pixel"], unseen["accuracy_pixel"]),
                "seen_with_fallback": seen["accuracy_with_fallback"],
                "unseen_with_fallback": unseen["accuracy_with_fallback"],
                "n_seen": seen["n"],
                "n_unseen": unseen["n"],
                "seconds": time.perf_counter() - started,
            }
        )
    return results


def markdown(results: list[dict]) -> str:
    lines = [
        "| model | Seen | Unseen | H | H (pixel IoU) | Seen (argmax fallback) | "
        "Unseen (argmax fallback) | n |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['model']} | {r['seen']:.3f} | {r['unseen']:.3f} | {r['h']:.3f} | "
            f"{r.get('h_pixel', float('nan')):.3f} | "
            f"{r['seen_with_fallback']:.3f} | {r['unseen_with_fallback']:.3f} | "
            f"{r['n_seen']} / {r['n_unseen']} |"
        )
    return "\n".join(lines)


def main() -> None:
    cfg = tyro.cli(ScoreConfig)
    results = score(cfg)
    print(markdown(results))
    if cfg.out is not None:
        cfg.out.parent.mkdir(parents=True, exist_ok=True)
        cfg.out.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
