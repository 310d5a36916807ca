"""CPU latency of every grasp model: median seconds per image over N timed runs.

    python -m benchmarks.model_speed [--runs 50 --threads 2]

Batch 1, no gradient (so GraspMamba's scan runs sequentially), after warm-up runs; the text
embedding is precomputed, as the policies cache it per instruction. GraspMamba-T runs at
224², 320² and 448² to show how its cost grows with the number of tokens. Prints a
Markdown table.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass

import tyro


@dataclass(frozen=True)
class SpeedConfig:
    runs: int = 50
    """Timed forward passes per row (the median is reported)."""
    warmup: int = 5
    """Untimed passes first (oneDNN picks kernels on the first calls)."""
    threads: int = 2
    """torch CPU threads."""
    text_dim: int = 384
    """Embedding size fed to the models (384 = MiniLM)."""
    t_sizes: tuple[int, ...] = (224, 320, 448)
    """Input sides for GraspMamba-T."""
    include_t: bool = True
    """Also time GraspMamba with the MambaVision-T backbone."""


def _rows(cfg: SpeedConfig) -> list[tuple[str, str, dict, int]]:
    rows = [
        ("GraspMamba (small)", "graspmamba", {"backbone": "small"}, 224),
        ("GraspMamba, no fusion (small)", "graspmamba-nofusion", {"backbone": "small"}, 224),
        ("GR-ConvNet + text", "grconvnet", {}, 224),
        ("GG-CNN + text", "ggcnn", {}, 224),
    ]
    if cfg.include_t:
        rows += [("GraspMamba-T", "graspmamba", {"backbone": "T"}, s) for s in cfg.t_sizes]
    return rows


def time_model(model, size: int, cfg: SpeedConfig) -> float:
    """Median wall-clock seconds of one batch-1 forward pass at ``size``²."""
    import torch

    image = torch.randn(1, 3, size, size)
    text = torch.randn(1, cfg.text_dim)
    times = []
    with torch.no_grad():
        for i in range(cfg.warmup + cfg.runs):
            start = time.perf_counter()
            model(image, text)
            if i >= cfg.warmup:
                times.append(time.perf_counter() - start)
    return statistics.median(times)


def run(cfg: SpeedConfig) -> list[dict]:
    import torch
    from tqdm import tqdm

    from policies.models import build_model

    torch.set_num_threads(cfg.threads)
    torch.manual_seed(0)
    results = []
    for label, name, kwargs, size in tqdm(_rows(cfg), desc="models"):
        model = build_model(name, text_dim=cfg.text_dim, **kwargs).eval()
        params = sum(p.numel() for p in model.parameters())
        results.append(
            {
                "model": label,
                "size": size,
                "params": params,
                "seconds": time_model(model, size, cfg),
            }
        )
    return results


def markdown_table(results: list[dict], threads: int) -> str:
    ref = next((r["seconds"] for r in results if r["model"].startswith("GR-ConvNet")), None)
    lines = [
        f"| model | input | params | median s/image (CPU, {threads} threads, batch 1) "
        "| × GR-ConvNet |",
        "|---|---|---|---|---|",
    ]
    for r in results:
        ratio = f"{r['seconds'] / ref:.2f}" if ref else "–"
        lines.append(
            f"| {r['model']} | {r['size']}² | {r['params'] / 1e6:.2f} M | {r['seconds']:.4f} | {ratio} |"
        )
    return "\n".join(lines)


def main() -> None:
    cfg = tyro.cli(SpeedConfig)
    print(markdown_table(run(cfg), cfg.threads))


if __name__ == "__main__":
    main()
