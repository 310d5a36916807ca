"""Checks of a ``policies.train`` configuration that need no torch and write nothing.

Run by the CLI before any work, so a missing dataset or checkpoint, an unknown split or a
count out of range is one line (exit status 2) and leaves no empty ``--out`` folder.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lgrasp_env.cli_errors import ConfigError, require

MAKE_DATASET = "python -m benchmarks.make_dataset --out DIR --samples 10000 --size 416"
# Models whose class sets needs_masks (named here so that this check imports no torch).
MASK_MODELS = ("maskgrasp", "det-seg-refine")


def check_train_config(cfg: Any) -> None:
    """Raise ``ConfigError`` (or ``UnknownNameError``) naming the first field that cannot run."""
    from lgrasp_env.datasets.grasp_anything_layout import resolve_split

    data = Path(cfg.data)
    if not data.is_dir():
        raise ConfigError(f"--data {data}: no such folder; make a dataset first: {MAKE_DATASET}")
    if not (data / "split").is_dir():
        raise ConfigError(
            f"--data {data}: not a Grasp-Anything-layout dataset (no split/ folder); "
            f"make one with: {MAKE_DATASET}"
        )
    for flag, split in (("--train-split", cfg.train_split), ("--val-split", cfg.val_split)):
        if flag == "--val-split" and split == "holdout":
            continue
        path = resolve_split(data, split)
        require(path.is_file(), flag, f"{split}: no split file {path}")
    require(cfg.epochs >= 1, "--epochs", f"must be >= 1 (got {cfg.epochs})")
    if cfg.stop_after_epochs is not None:
        require(
            cfg.stop_after_epochs >= 1,
            "--stop-after-epochs",
            f"must be >= 1 (got {cfg.stop_after_epochs})",
        )
    require(cfg.batch_size >= 1, "--batch-size", f"must be >= 1 (got {cfg.batch_size})")
    require(cfg.lr > 0, "--lr", f"must be > 0 (got {cfg.lr})")
    require(cfg.image_size >= 32, "--image-size", f"must be >= 32 (got {cfg.image_size})")
    require(cfg.threads >= 1, "--threads", f"must be >= 1 (got {cfg.threads})")
    triplet_weight = getattr(cfg, "triplet_weight", 0.0)
    require(triplet_weight >= 0, "--triplet-weight", f"must be >= 0 (got {triplet_weight})")
    resample = getattr(cfg, "resample_instructions", 0.0)
    require(
        0.0 <= resample <= 1.0, "--resample-instructions", f"must be in [0, 1] (got {resample})"
    )
    require(cfg.num_workers >= 0, "--num-workers", f"must be >= 0 (got {cfg.num_workers})")
    require(
        0.0 < cfg.holdout_fraction < 1.0,
        "--holdout-fraction",
        f"must be in (0, 1) (got {cfg.holdout_fraction})",
    )
    if cfg.text_encoder == "clip" and cfg.text_encoder_path is None:
        raise ConfigError("--text-encoder clip needs --text-encoder-path (local CLIP weights)")
    rn50 = getattr(cfg, "clip_rn50_path", None)
    if rn50 is not None and not Path(rn50).is_file():
        raise ConfigError(f"--clip-rn50-path {rn50}: no such file (OpenAI's RN50.pt, local)")
    if cfg.model == "clip-fusion":
        proposer = getattr(cfg, "proposal_checkpoint", None) or default_proposer(
            getattr(cfg, "use_depth", False)
        )
        if not Path(proposer).is_file():
            raise ConfigError(
                f"--proposal-checkpoint {proposer}: no such GR-ConvNet checkpoint; train one "
                "with `python -m policies.train --model grconvnet ...` and pass its best.pt"
            )
    if cfg.model in MASK_MODELS:
        from lgrasp_env.datasets import MASK_DIR, has_instance_masks

        if not has_instance_masks(data):
            raise ConfigError(
                f"--model {cfg.model} trains on instance masks, but {data / MASK_DIR} has none; "
                f"add them with: python -m benchmarks.add_instance_masks --data {data}"
            )
    if cfg.init_from is not None and not Path(cfg.init_from).is_file():
        raise ConfigError(f"--init-from {cfg.init_from}: no such checkpoint file")
    if cfg.resume and not (Path(cfg.out) / "last.pt").is_file():
        raise ConfigError(f"--resume: no checkpoint to resume from at {Path(cfg.out) / 'last.pt'}")


def default_proposer(use_depth: bool) -> Path:
    """CLIP-Fusion's proposer when none is given: the committed GR-ConvNet trained on the
    same input, ``grconvnet`` (RGB-D) or ``grconvnet-rgb`` (the one the committed
    ``clip-fusion`` was trained with, before the defaults read depth)."""
    import policies

    path = policies.checkpoint_path("grconvnet" if use_depth else "grconvnet-rgb")
    assert path is not None
    return path
