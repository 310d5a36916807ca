"""Publish a training run's best checkpoint as a registered policy's committed weights.

    python -m policies.export_checkpoint --run runs/train-graspmamba --name graspmamba \
        [--scores runs/scores.json]

Copies ``RUN/best.pt`` to ``policies/checkpoints/NAME.pt`` (weights as float16 unless
``--no-half``; refusing anything over ``--max-mb``) and writes ``NAME.json`` beside it: the command that trained it (rebuilt from
the configuration stored in the checkpoint), the dataset it was trained on with the sha256
of its manifest and configuration, the validation metrics of the chosen epoch, and, when
``--scores`` (``benchmarks.score_models --out``) is given, its Seen / Unseen / H.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tyro

from lgrasp_env.exceptions import AssetError

DATASET_FILES = ("manifest.jsonl", "dataset_config.json")


@dataclass(frozen=True)
class ExportConfig:
    run: Path
    """Training output folder holding best.pt."""
    name: str
    """Registered policy name (graspmamba, graspmamba-nofusion, grconvnet, ggcnn, lgd, llgd)."""
    scores: Path | None = None
    """JSON written by ``benchmarks.score_models --out`` to copy this model's row from."""
    checkpoint_dir: Path | None = None
    """Destination folder (default: policies/checkpoints)."""
    max_mb: float = 20.0
    """Refuse checkpoints larger than this."""
    half: bool = True
    """Store floating-point weights as float16: half the file, and ``load_state_dict`` casts
    them back to the model's float32 (the scores are measured on the exported file)."""
    regeneration_of: str | None = None
    """sha256 of the dataset this run's data regenerates (its documented command run again on
    another machine, where a few scenes can differ): recorded as ``data.regeneration_of``."""
    data_note: str = ""
    """Why the data hash differs from the original, recorded as ``data.note``."""


def _check_sha256(field: str, value: str) -> None:
    if len(value) != 64 or any(c not in "0123456789abcdef" for c in value):
        raise ValueError(f"{field} must be a sha256: 64 lowercase hex digits, got {value!r}")


def dataset_fingerprint(root: Path) -> dict[str, str]:
    """sha256 of the files that pin a generated dataset (its scene list and its settings)."""
    digest = hashlib.sha256()
    for name in DATASET_FILES:
        path = root / name
        if not path.is_file():
            raise AssetError(f"{root} is not a generated dataset: {name} is missing")
        digest.update(name.encode() + b"\0" + path.read_bytes())
    return {"root": str(root), "files": ", ".join(DATASET_FILES), "sha256": digest.hexdigest()}


def train_command(train_config: dict[str, Any]) -> str:
    """The ``policies.train`` command line for a stored config (fields that differ from the
    defaults, plus the required ones)."""
    from policies.train import TrainConfig

    defaults = {
        f.name: f.default
        for f in dataclasses.fields(TrainConfig)
        if f.default is not dataclasses.MISSING
    }
    parts = ["python -m policies.train", f"--model {train_config['model']}"]
    for key, value in train_config.items():
        if key in ("model", "resume") or (key in defaults and value == defaults[key]):
            continue
        flag = "--" + key.replace("_", "-")
        if isinstance(value, bool):
            parts.append(flag if value else "--no-" + key.replace("_", "-"))
        elif value is None:
            parts.append(f"{flag} None")
        else:
            parts.append(f"{flag} {value}")
    return " ".join(parts)


def export(cfg: ExportConfig) -> Path:
    import torch

    import policies

    if cfg.name not in policies.available_policies() or policies.checkpoint_path(cfg.name) is None:
        learned = [n for n in policies.available_policies() if policies.checkpoint_path(n)]
        raise ValueError(f"unknown learned policy {cfg.name!r}; valid: {', '.join(learned)}")
    if cfg.regeneration_of is not None:
        _check_sha256("--regeneration-of", cfg.regeneration_of)
    source = cfg.run / "best.pt"
    if not source.is_file():
        raise AssetError(f"no best.pt in {cfg.run}: train first (python -m policies.train)")
    ckpt = torch.load(source, map_location="cpu", weights_only=False)
    if ckpt["model"] != policies.trained_model(cfg.name):
        expected = policies.trained_model(cfg.name)
        raise ValueError(f"{source} holds a {ckpt['model']!r} model, not {expected!r}")
    out_dir = cfg.checkpoint_dir or policies.CHECKPOINT_DIR
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{cfg.name}.pt"
    if cfg.half:
        ckpt["state_dict"] = {
            k: v.half() if v.is_floating_point() else v for k, v in ckpt["state_dict"].items()
        }
    tmp = target.with_suffix(".tmp")
    torch.save(ckpt, tmp)
    size_mb = tmp.stat().st_size / 2**20
    if size_mb > cfg.max_mb:
        tmp.unlink()
        raise ValueError(f"{cfg.name}: {size_mb:.1f} MB, over the {cfg.max_mb} MB limit")
    try:
        card: dict[str, Any] = {
            "policy": cfg.name,
            "file": target.name,
            "size_mb": round(size_mb, 2),
            # policies.load refuses the file unless it hashes to this.
            "sha256": hashlib.sha256(tmp.read_bytes()).hexdigest(),
            "train_command": train_command(ckpt["train_config"]),
            # Every stage, oldest first, when the run started from another's weights.
            "train_commands": [
                train_command(c) for c in [*ckpt.get("init_chain", []), ckpt["train_config"]]
            ],
            "train_config": ckpt["train_config"],
            "data": _data_record(cfg, Path(ckpt["train_config"]["data"])),
            "epoch": ckpt["epoch"],
            "validation": ckpt["metrics"],
            "parameters": sum(
                v.numel()
                for k, v in ckpt["state_dict"].items()
                if not k.endswith(("running_mean", "running_var", "num_batches_tracked"))
            ),
        }
        if cfg.scores is not None:
            rows = [r for r in json.loads(cfg.scores.read_text()) if r["model"] == cfg.name]
            if not rows:
                raise ValueError(f"{cfg.scores} has no row for {cfg.name!r}")
            card["test_metric"] = {**rows[-1], "checkpoint": target.name}
    except BaseException:
        tmp.unlink(missing_ok=True)  # no half-exported file left beside the committed ones
        raise
    # File and card replaced back to back, each atomically: a loader sees a matching pair or
    # a clear sha256 mismatch, never a torn file.
    card_tmp = out_dir / f"{cfg.name}.json.tmp"
    card_tmp.write_text(json.dumps(card, indent=2) + "\n")
    tmp.replace(target)
    card_tmp.replace(out_dir / f"{cfg.name}.json")
    return target


def _data_record(cfg: ExportConfig, root: Path) -> dict[str, str]:
    record = dataset_fingerprint(root)
    if cfg.regeneration_of is not None:
        record["regeneration_of"] = cfg.regeneration_of
    if cfg.data_note:
        record["note"] = cfg.data_note
    return record


def main() -> None:
    print(export(tyro.cli(ExportConfig)))


if __name__ == "__main__":
    main()
