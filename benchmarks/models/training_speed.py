"""Training throughput on this CPU, old input pipeline against new, in one run:

    python -m benchmarks.models.training_speed --data DIR [--model graspmamba --batches 12]

Each row trains the same model (fresh weights, same seed, the committed checkpoints' settings:
128² input, batch 8, 1 thread, positive weight 50) for ``--batches`` batches after ``--warmup``
untimed ones and reports samples/s per core, wall clock and process CPU time, plus where the
time went (preparing batches, text embeddings, network step). Rows:

- ``jpeg``: every item decodes its JPEG and resizes it; instructions are embedded as batches
  first meet them; AdamW loops over tensors (the pipeline the primitives checkpoints were
  trained with);
- ``cache``: images from the decoded uint8 cache, every instruction embedded up front, and
  ``policies.train``'s fused AdamW;
- ``cache+bf16``: the same with bf16 autocast for the network;
- ``cache+fast``: the cache with GraspMamba's CPU-lean architecture (``--head bilinear-half
  --fit-windows``: no full-resolution conv, no padded windows); a different network, so its
  checkpoints are trained with those flags (``cache+fast+bf16`` adds autocast);
- ``cache+scenes`` / ``cache+fast+scenes``: the committed / lean network on scene batches
  (``policies.train --scene-batches``): a scene's samples in a row, one augmentation per scene,
  and the image convolutions (GraspMamba's backbone and fusions' image side, the baselines'
  encoders up to the text bottleneck) run once per distinct view of a batch. The gain grows
  with the samples a scene has (the household data: 3.3);
- ``cache+quarter`` / ``cache+quarter+scenes``: the lean network with the head's convs at H/4
  (``--head bilinear-quarter``), without / on scene batches.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import tyro


@dataclass(frozen=True)
class TrainingSpeedConfig:
    data: Path
    """Dataset root in the Grasp-Anything layout (e.g. from benchmarks.make_dataset)."""
    model: Literal["graspmamba", "graspmamba-nofusion", "grconvnet", "ggcnn"] = "graspmamba"
    """Architecture to time."""
    split: str = "train"
    """Split the batches are drawn from."""
    batches: int = 12
    """Timed batches per row."""
    warmup: int = 2
    """Untimed batches first (oneDNN picks kernels, the cache is built)."""
    batch_size: int = 8
    image_size: int = 128
    threads: int = 1
    rows: tuple[str, ...] = ("jpeg", "cache", "cache+scenes", "cache+fast", "cache+fast+scenes")
    """Which pipelines to time, in order (ROWS; the +bf16 rows on request: without AMX or
    AVX-512-BF16 they run about 10x slower than fp32)."""
    out: Path | None = None
    """Also write the rows as JSON here."""


ROWS = (
    "jpeg",
    "cache",
    "cache+bf16",
    "cache+scenes",
    "cache+fast",
    "cache+fast+bf16",
    "cache+fast+scenes",
    "cache+quarter",
    "cache+quarter+scenes",
)


def _model_kwargs(
    model: str, image_size: int, text_dim: int, fast: bool = False, quarter: bool = False
) -> dict:
    kwargs: dict = {"in_channels": 3, "text_dim": text_dim}
    fast = fast or quarter
    if model.startswith("graspmamba"):
        head = "bilinear-quarter" if quarter else "bilinear-half" if fast else "bilinear"
        return kwargs | {"backbone": "small", "fusion_dim": 64, "head": head, "fit_windows": fast}
    if fast:
        raise ValueError(f"row +fast: only graspmamba models have a lean variant, not {model!r}")
    kwargs |= {"image_size": image_size}
    return kwargs | ({"channel_size": 16} if model == "grconvnet" else {})


def time_row(cfg: TrainingSpeedConfig, row: str) -> dict[str, float | str]:
    import torch

    from policies.data import (
        GraspAnythingDataset,
        collate_grasp_samples,
        collate_shared_views,
        scene_grouped_order,
    )
    from policies.models import build_model
    from policies.models.losses import default_loss_kind, grasp_map_loss
    from policies.text_encoders import build_text_encoder
    from policies.train import make_optimizer, precompute_text_embeddings

    if row not in ROWS:
        raise ValueError(f"row must be one of {', '.join(ROWS)}, got {row!r}")
    bf16, fast, scenes = row.endswith("+bf16"), "+fast" in row, row.endswith("+scenes")
    quarter = "+quarter" in row
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(0)
    cached = row != "jpeg"
    dataset = GraspAnythingDataset(
        cfg.data,
        cfg.split,
        cfg.image_size,
        True,
        False,
        0,
        min_zoom=1.0,
        decoded_cache=cached,
        scene_augment=scenes,
    )
    needed = (cfg.warmup + cfg.batches) * cfg.batch_size
    if len(dataset) < needed:
        raise ValueError(f"split {cfg.split!r} has {len(dataset)} samples; {needed} needed")
    encoder = build_text_encoder("minilm")
    model = build_model(
        cfg.model, **_model_kwargs(cfg.model, cfg.image_size, encoder.dim, fast, quarter)
    )
    if row == "jpeg":  # the optimizer the pipeline had then: a loop over tensors
        optimizer = torch.optim.AdamW(model.parameters(), lr=1e-3)
    else:
        optimizer = make_optimizer(model, 1e-3, 0.01)
    loss_kind = default_loss_kind(cfg.model)
    if scenes:
        order = scene_grouped_order(dataset.stems, 0, 0)
    else:
        order = torch.randperm(len(dataset), generator=torch.Generator().manual_seed(0)).tolist()
    collate = collate_shared_views if scenes else collate_grasp_samples
    text_s = 0.0
    if cached:
        subset = torch.utils.data.Subset(dataset, order[:needed])
        start = time.perf_counter()
        precompute_text_embeddings(encoder, subset)
        text_s = time.perf_counter() - start
    parts = {"data": 0.0, "text": 0.0, "step": 0.0}
    wall, cpu, images = 0.0, 0.0, 0
    for b in range(cfg.warmup + cfg.batches):
        timed = b >= cfg.warmup
        w0, c0 = time.perf_counter(), time.process_time()
        batch = collate([dataset[i] for i in order[b * cfg.batch_size : (b + 1) * cfg.batch_size]])
        t1 = time.perf_counter()
        text = encoder.encode(batch["instruction"])
        t2 = time.perf_counter()
        target = {k: batch[k] for k in ("pos", "cos", "sin", "width")}
        with torch.autocast("cpu", torch.bfloat16, enabled=bf16):
            shared = {"image_index": batch["image_index"]} if scenes else {}
            maps = model(batch["image"], text, **shared)
        maps = type(maps)(*(m.float() for m in maps))
        loss = grasp_map_loss(maps, target, loss_kind, 50.0)["loss"]
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        t3 = time.perf_counter()
        if timed:
            parts["data"] += t1 - w0
            parts["text"] += t2 - t1
            parts["step"] += t3 - t2
            wall += t3 - w0
            images += len(batch["image"])
            cpu += time.process_time() - c0
    samples = cfg.batches * cfg.batch_size
    return {
        "row": row,
        "model": cfg.model,
        "samples_per_s_per_core": round(samples / wall / cfg.threads, 2),
        "samples_per_cpu_s": round(samples / cpu, 2),
        "ms_data": round(parts["data"] / samples * 1e3, 1),
        "ms_text": round(parts["text"] / samples * 1e3, 1),
        "ms_step": round(parts["step"] / samples * 1e3, 1),
        "text_precompute_s": round(text_s, 2),
        "images_per_batch": round(images / cfg.batches, 2),
    }


def main(cfg: TrainingSpeedConfig) -> list[dict[str, float | str]]:
    unknown = [row for row in cfg.rows if row not in ROWS]
    if unknown:
        raise ValueError(f"--rows: unknown {unknown}; valid rows: {', '.join(ROWS)}")
    rows = [time_row(cfg, row) for row in cfg.rows]
    base = rows[0]["samples_per_cpu_s"]
    print(
        "| pipeline | samples/s per core (wall) | per CPU-second | × first | "
        "data ms | text ms | network ms |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        ratio = float(r["samples_per_cpu_s"]) / float(base)
        print(
            f"| {r['row']} | {r['samples_per_s_per_core']} | {r['samples_per_cpu_s']} | "
            f"{ratio:.2f} | {r['ms_data']} | {r['ms_text']} | {r['ms_step']} |"
        )
    if cfg.out is not None:
        settings = {k: str(v) for k, v in vars(cfg).items()}
        cfg.out.write_text(json.dumps({"config": settings, "rows": rows}, indent=1) + "\n")
    return rows


if __name__ == "__main__":
    main(tyro.cli(TrainingSpeedConfig))
