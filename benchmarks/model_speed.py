"""CPU latency of every grasp model: median seconds per image over N timed runs.

    python -m benchmarks.model_speed [--runs 50 --threads 2]

Batch 1, no gradient (so GraspMamba's scan runs sequentially), after warm-up rounds; the text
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


def run(cfg: SpeedConfig) -> list[dict]:
    """Time every row; runs are interleaved round-robin across rows, so a load change on a
    shared machine hits all models alike and the ratios stay fair."""
    import torch
    from tqdm import tqdm

    from policies.models import build_model

    torch.set_num_threads(cfg.threads)
    torch.manual_seed(0)
    rows = _rows(cfg)
    models: dict[tuple[str, str], torch.nn.Module] = {}
    for _, name, kwargs, _ in rows:
        key = (name, repr(sorted(kwargs.items())))
        if key not in models:
            models[key] = build_model(name, text_dim=cfg.text_dim, **kwargs).eval()
    inputs = [(torch.randn(1, 3, size, size), torch.randn(1, cfg.text_dim)) for *_, size in rows]
    nets = [models[(name, repr(sorted(kwargs.items())))] for _, name, kwargs, _ in rows]
    times: list[list[float]] = [[] for _ in rows]
    with torch.no_grad():
        for i in tqdm(range(cfg.warmup + cfg.runs), desc="rounds"):
            for j, (net, (image, text)) in enumerate(zip(nets, inputs, strict=True)):
                start = time.perf_counter()
                net(image, text)
                if i >= cfg.warmup:
                    times[j].append(time.perf_counter() - start)
    return [
        {
            "model": label,
            "size": size,
            "params": sum(p.numel() for p in net.parameters()),
            "seconds": statistics.median(t),
        }
        for (label, _, _, size), net, t in zip(rows, nets, times, strict=True)
    ]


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
