"""Train a grasp model on a Grasp-Anything-layout dataset (CPU or CUDA).

    python -m benchmarks.make_dataset --out DIR --samples 10000 --size 416   # first: a dataset
    python -m policies.train --model graspmamba --data DIR --out DIR [--epochs 30 ...]

AdamW on the map losses (smooth-L1; MSE for GG-CNN; LGD / LLGD: their diffusion and
consistency objectives, ``policies.models.lgd``), the rectangle metric on the validation
split after every epoch, ``OUT/last.pt`` (with optimiser state, also every ``--save-every``
batches) and ``OUT/best.pt`` (weights only, by validation accuracy), ``OUT/log.csv`` and
TensorBoard logs when tensorboard is installed. ``--resume`` continues from ``OUT/last.pt``
at the batch where it stopped: batch order depends only on (seed, epoch). ``--init-from CKPT``
starts a new run (new optimiser and schedule) from another run's weights, e.g. a second cosine
cycle; the checkpoints it writes carry the configs of every earlier stage (``init_chain``).
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import tyro

from lgrasp_env.exceptions import AssetError
from policies.model_names import ModelName

if TYPE_CHECKING:
    import torch

# torch is imported inside the functions that use it, so --help and config errors are fast.

LOG_FIELDS = (
    "epoch",
    "train_loss",
    "val_loss",
    "val_accuracy",
    "val_samples",
    "lr",
    "seconds",
)
CHECKPOINT_FORMAT = 1


@dataclass(frozen=True)
class TrainConfig:
    data: Path
    """Dataset root in the Grasp-Anything layout (image/, grasp_label_positive/, split/...)."""
    out: Path
    """Output folder for checkpoints and logs."""
    model: ModelName = "graspmamba"
    """Architecture to train."""
    backbone: str = "small"
    """GraspMamba backbone config: small (CPU), T, T2 or S."""
    fusion_dim: int = 128
    """GraspMamba fused-map channels F."""
    head: Literal["grconvnet", "bilinear", "bilinear-half", "bilinear-quarter"] = "grconvnet"
    """GraspMamba output head: grconvnet (transposed convs), bilinear (half the step),
    bilinear-half (its convs at H/4 and H/2, no full-resolution conv) or bilinear-quarter
    (both at H/4)."""
    fit_windows: bool = False
    """GraspMamba: shrink the backbone's windows to maps smaller than them (128² input: the
    8×8 and 4×4 maps are not padded to 14×14 and 7×7)."""
    channel_size: int = 32
    """GR-ConvNet (and LGD / LLGD encoder) filters in the first layer (32 published; the
    bottleneck has 4x); CLIPort's and Det-Seg-Refine's first-stage channels; MaskGrasp's
    1/2-scale channels."""
    faithful: bool = False
    """Baselines: reproduce LGD's detach of visual features (encoder never trains)."""
    clip_rn50_path: Path | None = None
    """CLIPort: OpenAI's CLIP-RN50 weights (RN50.pt, local) as the frozen semantic stream;
    None trains a small ResNet in its place."""
    proposal_checkpoint: Path | None = None
    """CLIP-Fusion: the frozen GR-ConvNet whose top-K rectangles are scored (a policies.train
    checkpoint; None: the committed GR-ConvNet on the run's input, ``grconvnet`` (RGB-D)
    with --use-depth, else ``grconvnet-rgb``)."""
    text_encoder: Literal["minilm", "clip"] = "minilm"
    """Frozen sentence encoder."""
    text_encoder_path: Path | None = None
    """Local weights folder for the text encoder (required for clip)."""
    train_split: str = "train"
    """Training split name or .obj stem list."""
    val_split: str = "holdout"
    """Validation split for choosing best.pt: holdout (``holdout_fraction`` of the training
    scenes, never trained on, so no test split is looked at), a split name or .obj stem list."""
    holdout_fraction: float = 0.05
    """Fraction of the training scenes held out when ``val_split`` is holdout (the same scenes
    for every run on a dataset, whatever its seed, so chained and compared runs agree)."""
    image_size: int = 224
    """Network input side (pixels)."""
    use_depth: bool = False
    """Add depth as a fourth input channel."""
    augment: bool = True
    """Random 90° rotations and zoom on the training split."""
    min_zoom: float = 0.5
    """Smallest crop side (fraction) of the zoom augmentation; 1.0 keeps the camera's scale."""
    epochs: int = 30
    """Number of epochs (the length of the learning-rate schedule)."""
    stop_after_epochs: int | None = None
    """Stop after this many epochs, the schedule still spanning ``epochs`` (a time-boxed run;
    resuming with a larger value continues it exactly)."""
    batch_size: int = 8
    """Training batch size."""
    lr: float = 1e-3
    """AdamW learning rate (cosine-annealed to 1% over the epochs)."""
    weight_decay: float = 1e-2
    """AdamW weight decay."""
    grad_clip: float = 10.0
    """Gradient-norm clip (0 disables)."""
    loss: Literal["auto", "smooth_l1", "mse"] = "auto"
    """Map loss; auto = each model's published loss (MSE for GG-CNN, else smooth-L1)."""
    positive_weight: float = 1.0
    """Weight of grasp pixels in the map losses (1: the published plain mean; see
    ``grasp_map_loss``)."""
    triplet_weight: float = 1.0
    """MaskGrasp: weight of its triplet correspondence loss (0 trains without it)."""
    scene_batches: bool = False
    """Keep each scene's samples together in the batch order, with one augmentation per scene
    and epoch; models that share views (GraspMamba, GR-ConvNet, GG-CNN) then run their image
    convolutions before the text once per distinct view of a batch
    (``policies.data.scene_batches``). Other models get one image per sample as usual."""
    resample_instructions: float = 0.0
    """Probability that a training sample's instruction is drawn anew each epoch from every
    expression naming its target alone in the scene (category and colour words as often as
    names; ``policies.data.instruction_resampling``). 0 keeps the stored instructions."""
    max_batches: int | None = None
    """Cap on training batches per epoch (None: the whole split)."""
    max_val_samples: int | None = None
    """Cap on validation samples (None: the whole split)."""
    decode_width_scale: float | None = None
    """Width-map scale used to decode rectangles (None: image_size/2, the targets' scaling;
    150 is GR-ConvNet's, 1.34x too long at 224). Smoothing and peak spacing scale with
    image_size."""
    device: str = "cpu"
    """torch device, e.g. cpu or cuda."""
    threads: int = 2
    """torch CPU threads."""
    num_workers: int = 0
    """DataLoader worker processes."""
    decoded_cache: bool = True
    """Decode every image once into a uint8 cache under DATA/cache (see DecodedImageCache)
    instead of decoding JPEGs for every item."""
    precision: Literal["fp32", "bf16"] = "fp32"
    """Training arithmetic: fp32, or bf16 autocast (CPU with AMX/AVX-512-BF16, or CUDA);
    weights, optimiser and the selective scan stay fp32."""
    seed: int = 0
    """Seed for weights, batch order, augmentation and dropout."""
    save_every: int = 0
    """Also write last.pt every N training batches (0: once per epoch)."""
    resume: bool = False
    """Continue from OUT/last.pt."""
    init_from: Path | None = None
    """Start from the weights of this training checkpoint (another run's best.pt or last.pt,
    same model and architecture), with a fresh optimiser and learning-rate schedule."""


def _no_grad(function: Any) -> Any:
    """``torch.no_grad()`` as a decorator that imports torch at call time."""

    @functools.wraps(function)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        import torch

        with torch.no_grad():
            return function(*args, **kwargs)

    return wrapper


def _epoch_order(n: int, seed: int, epoch: int) -> list[int]:
    import torch

    generator = torch.Generator().manual_seed(seed * 100_003 + epoch)
    return torch.randperm(n, generator=generator).tolist()


def _model_kwargs(cfg: TrainConfig, text_dim: int) -> dict[str, Any]:
    in_channels = 4 if cfg.use_depth else 3
    kwargs: dict[str, Any] = {"in_channels": in_channels, "text_dim": text_dim}
    if cfg.model.startswith("graspmamba"):
        kwargs |= {"backbone": cfg.backbone, "fusion_dim": cfg.fusion_dim, "head": cfg.head}
        kwargs["fit_windows"] = cfg.fit_windows
    elif cfg.model in ("lgd", "llgd"):
        kwargs |= {"image_size": cfg.image_size, "channel_size": cfg.channel_size}
    elif cfg.model == "cliport":
        semantic = "resnet" if cfg.clip_rn50_path is None else "clip-rn50"
        kwargs |= {"width": cfg.channel_size, "semantic": semantic}
    elif cfg.model == "det-seg-refine":
        kwargs |= {"width": cfg.channel_size}
    elif cfg.model == "clip-fusion":
        from policies.models.clip_fusion import proposer_kwargs

        kwargs = proposer_kwargs(proposal_checkpoint(cfg), cfg, text_dim)
    elif cfg.model == "maskgrasp":
        kwargs |= {
            "channels": cfg.channel_size,
            "positive_weight": cfg.positive_weight,
            "triplet_weight": cfg.triplet_weight,
        }
    else:
        kwargs |= {"image_size": cfg.image_size, "faithful": cfg.faithful}
        if cfg.model == "grconvnet":
            kwargs["channel_size"] = cfg.channel_size
    return kwargs


def proposal_checkpoint(cfg: TrainConfig) -> Path:
    """CLIP-Fusion's proposal network: ``--proposal-checkpoint``, or the committed GR-ConvNet
    trained on the same input (``train_checks.default_proposer``)."""
    from policies.train_checks import default_proposer

    return Path(cfg.proposal_checkpoint or default_proposer(cfg.use_depth))


def load_frozen_parts(cfg: TrainConfig, model: torch.nn.Module) -> None:
    """Pretrained frozen parts a fresh model starts from: CLIPort's CLIP-RN50, CLIP-Fusion's
    GR-ConvNet (a resumed run then restores its own copy with the rest)."""
    if cfg.model == "cliport" and cfg.clip_rn50_path is not None:
        model.load_clip_rn50(cfg.clip_rn50_path)  # type: ignore[operator]
    if cfg.model == "clip-fusion":
        model.load_proposer(proposal_checkpoint(cfg))  # type: ignore[operator]


def _jsonable(cfg: TrainConfig) -> dict[str, Any]:
    return {k: (str(v) if isinstance(v, Path) else v) for k, v in dataclasses.asdict(cfg).items()}


def decode_config(cfg: TrainConfig):
    """Decoding for maps at the training resolution (see ``DecodeConfig.for_image_size``)."""
    from policies.models.grasp_decoding import DecodeConfig

    return DecodeConfig.for_image_size(cfg.image_size, cfg.decode_width_scale)


def make_checkpoint(
    cfg: TrainConfig,
    model: torch.nn.Module,
    metrics: dict[str, float],
    epoch: int,
    step: int,
    init_chain: list[dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """The weights-only checkpoint that ``LearnedGraspPolicy.from_checkpoint`` reads.
    ``init_chain``: train configs of the runs whose weights this one started from, oldest
    first (see ``--init-from``)."""
    return {
        "format": CHECKPOINT_FORMAT,
        "model": cfg.model,
        "config": model.config_dict(),  # type: ignore[operator]
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "text_encoder": cfg.text_encoder,
        "text_encoder_path": None if cfg.text_encoder_path is None else str(cfg.text_encoder_path),
        "image_size": cfg.image_size,
        "use_depth": cfg.use_depth,
        "decode": dataclasses.asdict(decode_config(cfg)),
        "metrics": metrics,
        "epoch": epoch,
        "step": step,
        "train_config": _jsonable(cfg),
        "init_chain": list(init_chain or []),
    }


def load_init_weights(cfg: TrainConfig, model: torch.nn.Module) -> list[dict[str, Any]]:
    """Load ``cfg.init_from``'s weights into ``model``; returns the chain of train configs
    that produced them (oldest first)."""
    import torch

    assert cfg.init_from is not None
    path = Path(cfg.init_from)
    if not path.is_file():
        raise AssetError(f"--init-from: no checkpoint at {path}")
    state = torch.load(path, map_location=cfg.device, weights_only=False)
    if state.get("model") != cfg.model:
        raise ValueError(f"--init-from: {path} holds a {state.get('model')!r}, not {cfg.model!r}")
    if not _same_architecture(state["config"], model):
        raise ValueError(
            f"--init-from: {path} was built as {state['config']}, this run builds "
            f"{model.config_dict()}; pass the same architecture flags"  # type: ignore[operator]
        )
    model.load_state_dict(state["state_dict"])
    return [*state.get("init_chain", []), state["train_config"]]


def make_optimizer(model: torch.nn.Module, lr: float, weight_decay: float) -> Any:
    """AdamW, fused: one kernel over all parameters instead of a loop over tensors (on this
    CPU 3.5 ms instead of 15 a GraspMamba-small step; the same update up to rounding)."""
    import torch

    return torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=weight_decay, fused=True)


def _same_architecture(saved: dict[str, Any], model: Any) -> bool:
    """A checkpoint made before a config field existed counts as that field's default."""
    current = model.config_dict()
    config = getattr(model, "config", None)
    if dataclasses.is_dataclass(config):
        defaults = {f.name: f.default for f in dataclasses.fields(config)}
        saved = {k: defaults[k] for k in current.keys() - saved.keys() if k in defaults} | saved
    return saved == current


@_no_grad
def evaluate(model, loader, encoder, cfg: TrainConfig, loss_kind: str) -> dict[str, float]:
    """Mean map loss and top-1 rectangle accuracy (IoU > 0.25, angle <= 30°) on ``loader``."""
    from lgrasp_env.metrics.rectangle_metric import rectangle_match
    from policies.models.grasp_decoding import decode_output, grasp_to_rectangle
    from policies.models.losses import model_loss

    model.eval()
    decode = decode_config(cfg)
    correct, seen, loss_sum = 0, 0, 0.0
    for batch in loader:
        image = batch["image"].to(cfg.device)
        size = len(batch["instruction"])
        if getattr(model, "generative", False):
            # Sampled (LGD / LLGD): seeded by the sample's position, so every epoch and
            # every rerun scores the same draws.
            from policies.models.lgd_validation import generative_loss_and_grasps

            batch_loss, decoded = generative_loss_and_grasps(
                model, image, encoder, batch, seen, cfg.seed
            )
            loss_sum += batch_loss * size
        else:
            maps = _forward(model, batch, encoder.encode(batch["instruction"]), cfg.device)
            target = {k: batch[k].to(cfg.device) for k in ("pos", "cos", "sin", "width")}
            losses = model_loss(model, maps, {**batch, **target}, loss_kind, cfg.positive_weight)
            loss_sum += float(losses["loss"]) * size  # type: ignore[arg-type]
            decoded = decode_output(model, maps, 1, decode)
        for grasps, gts in zip(decoded, batch["grasps"], strict=True):
            ok = bool(grasps) and len(gts) > 0
            correct += int(ok and rectangle_match(grasp_to_rectangle(grasps[0]), gts.numpy()))
            seen += 1
    return {
        "val_loss": loss_sum / max(seen, 1),
        "val_accuracy": correct / max(seen, 1),
        "val_samples": float(seen),
    }


def _forward(model: Any, batch: dict[str, Any], text: Any, device: str) -> Any:
    """The model's maps for a batch; a shared-views batch passes each sample's view."""
    image = batch["image"].to(device)
    if "image_index" in batch:
        return model(image, text, image_index=batch["image_index"].to(device))
    return model(image, text)


def _better(metrics: dict[str, float], best: dict[str, float] | None) -> bool:
    if best is None:
        return True
    key = (metrics["val_accuracy"], -metrics["val_loss"])
    return key > (best["val_accuracy"], -best["val_loss"])


def _save(obj: dict[str, Any], path: Path) -> None:
    import torch

    tmp = path.with_suffix(".tmp")
    torch.save(obj, tmp)
    tmp.replace(path)  # a crash mid-write never leaves a torn checkpoint


def train(cfg: TrainConfig, text_encoder: Any = None) -> dict[str, float]:
    """Run training; returns the best validation metrics. ``text_encoder`` (optional) replaces
    the one ``cfg`` names, e.g. to share a loaded encoder between runs."""
    import torch
    from torch.utils.data import DataLoader, Subset
    from tqdm import tqdm

    from policies.data import (
        GraspAnythingDataset,
        collate_grasp_samples,
        collate_shared_views,
        scene_grouped_order,
    )
    from policies.models import build_model
    from policies.models.losses import default_loss_kind, model_loss
    from policies.text_encoders import build_text_encoder

    # Accept plain strings from Python callers as tyro would give Paths.
    cfg = dataclasses.replace(cfg, data=Path(cfg.data), out=Path(cfg.out))
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    cfg.out.mkdir(parents=True, exist_ok=True)
    last_path, best_path, log_path = cfg.out / "last.pt", cfg.out / "best.pt", cfg.out / "log.csv"
    loss_kind = default_loss_kind(cfg.model) if cfg.loss == "auto" else cfg.loss

    encoder = text_encoder or build_text_encoder(
        cfg.text_encoder, cfg.text_encoder_path, cfg.device
    )
    model = build_model(cfg.model, **_model_kwargs(cfg, encoder.dim)).to(cfg.device)
    load_frozen_parts(cfg, model)
    optimizer = make_optimizer(model, cfg.lr, cfg.weight_decay)
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(
        optimizer, T_max=max(cfg.epochs, 1), eta_min=cfg.lr * 0.01
    )
    start_epoch, start_step, best = 0, 0, None
    init_chain = load_init_weights(cfg, model) if cfg.init_from is not None else []
    if cfg.resume:
        if not last_path.is_file():
            raise AssetError(f"--resume: no checkpoint to resume from at {last_path}")
        state = torch.load(last_path, map_location=cfg.device, weights_only=False)
        if state["model"] != cfg.model:
            raise ValueError(f"--resume: {last_path} holds a {state['model']!r}, not {cfg.model!r}")
        model.load_state_dict(state["state_dict"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        start_epoch, start_step, best = state["epoch"], state["step"], state.get("best")
        torch.set_rng_state(state["torch_rng"])

    from lgrasp_env.datasets import read_split
    from policies.data import holdout_scenes

    train_stems: Any = cfg.train_split
    val_stems: Any = cfg.val_split
    if cfg.val_split == "holdout":
        train_stems, val_stems = holdout_scenes(
            read_split(cfg.data, cfg.train_split), cfg.holdout_fraction
        )
    masks = bool(getattr(type(model), "needs_masks", False))  # mask-supervised models only
    train_set = GraspAnythingDataset(
        cfg.data,
        train_stems,
        cfg.image_size,
        cfg.augment,
        cfg.use_depth,
        cfg.seed,
        min_zoom=cfg.min_zoom,
        decoded_cache=cfg.decoded_cache,
        masks=masks,
        scene_augment=cfg.scene_batches,
        resample_instructions=cfg.resample_instructions,
    )
    val_set = GraspAnythingDataset(
        cfg.data,
        val_stems,
        cfg.image_size,
        False,
        cfg.use_depth,
        decoded_cache=cfg.decoded_cache,
        masks=masks,
    )
    for name, split_set in (("training", train_set), ("validation", val_set)):
        if len(split_set) == 0:
            split = cfg.train_split if name == "training" else cfg.val_split
            raise ValueError(
                f"{name} split {split!r} of {cfg.data} has no samples; pick another with "
                f"--{'train' if name == 'training' else 'val'}-split or generate more data"
            )
    if cfg.max_val_samples is not None:
        val_set = Subset(val_set, range(min(cfg.max_val_samples, len(val_set))))  # type: ignore[assignment]
    precompute_text_embeddings(encoder, train_set, val_set)
    share = cfg.scene_batches and bool(getattr(model, "shares_views", False))
    collate = collate_shared_views if share else collate_grasp_samples
    # Loaders get their own generators: drawing from the global one would shift dropout
    # masks after a resume.
    val_loader = DataLoader(
        val_set,
        cfg.batch_size,
        collate_fn=collate,
        num_workers=cfg.num_workers,
        generator=torch.Generator().manual_seed(cfg.seed),
    )
    batches = math.ceil(len(train_set) / cfg.batch_size)
    if cfg.max_batches is not None:
        batches = min(batches, cfg.max_batches)
    writer = _tensorboard(cfg.out)

    def save_last(epoch: int, step: int) -> None:
        ckpt = make_checkpoint(cfg, model, best or {}, epoch, step, init_chain)
        ckpt |= {
            "optimizer": optimizer.state_dict(),
            "scheduler": scheduler.state_dict(),
            "best": best,
            "torch_rng": torch.get_rng_state(),
        }
        _save(ckpt, last_path)

    last_epoch = cfg.epochs if cfg.stop_after_epochs is None else cfg.stop_after_epochs
    for epoch in range(start_epoch, min(cfg.epochs, last_epoch)):
        started = time.perf_counter()
        train_set.set_epoch(epoch)
        if cfg.scene_batches:
            order = scene_grouped_order(train_set.stems, cfg.seed, epoch)
        else:
            order = _epoch_order(len(train_set), cfg.seed, epoch)
        order = order[: batches * cfg.batch_size]
        skip = start_step if epoch == start_epoch else 0
        loader = DataLoader(
            Subset(train_set, order[skip * cfg.batch_size :]),
            cfg.batch_size,
            collate_fn=collate,
            num_workers=cfg.num_workers,
            generator=torch.Generator().manual_seed(cfg.seed + epoch),
        )
        model.train()
        total, count = 0.0, 0
        bar = tqdm(loader, desc=f"epoch {epoch + 1}/{cfg.epochs}", initial=skip, total=batches)
        for step, batch in enumerate(bar, start=skip + 1):
            image = batch["image"].to(cfg.device)
            text = encoder.encode(batch["instruction"])
            if getattr(model, "generative", False):  # LGD / LLGD: their own objectives
                with _autocast(cfg):
                    loss = model.training_loss(image, text, batch["grasps"])["loss"].float()
            else:
                target = {k: batch[k].to(cfg.device) for k in ("pos", "cos", "sin", "width")}
                with _autocast(cfg):
                    maps = _forward(model, batch, text, cfg.device)
                maps = type(maps)(*(m.float() for m in maps))
                loss = model_loss(model, maps, {**batch, **target}, loss_kind, cfg.positive_weight)
                loss = loss["loss"]
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.grad_clip > 0:
                torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
            optimizer.step()
            total, count = total + loss.item(), count + 1
            bar.set_postfix(loss=f"{total / count:.4f}")
            if cfg.save_every and step % cfg.save_every == 0 and step < batches:
                save_last(epoch, step)
        scheduler.step()
        metrics = {"train_loss": total / max(count, 1)}
        metrics |= evaluate(model, val_loader, encoder, cfg, loss_kind)
        metrics |= {"lr": optimizer.param_groups[0]["lr"], "seconds": time.perf_counter() - started}
        if _better(metrics, best):
            best = {**metrics, "epoch": float(epoch + 1)}
            _save(make_checkpoint(cfg, model, best, epoch + 1, 0, init_chain), best_path)
        save_last(epoch + 1, 0)
        _log(log_path, {"epoch": epoch + 1, **metrics})
        if writer is not None:
            for key, value in metrics.items():
                writer.add_scalar(key, value, epoch + 1)
        tqdm.write(
            f"epoch {epoch + 1}: train {metrics['train_loss']:.4f} val {metrics['val_loss']:.4f} "
            f"acc {metrics['val_accuracy']:.3f} ({int(metrics['val_samples'])} samples)"
        )
    if writer is not None:
        writer.close()
    return best or {}


def _autocast(cfg: TrainConfig):
    import torch

    if cfg.precision not in ("fp32", "bf16"):
        raise ValueError(f"precision must be fp32 or bf16, got {cfg.precision!r}")
    device_type = "cuda" if str(cfg.device).startswith("cuda") else "cpu"
    return torch.autocast(device_type, torch.bfloat16, enabled=cfg.precision == "bf16")


def precompute_text_embeddings(encoder: Any, *datasets: Any, chunk: int = 256) -> int:
    """Encode every distinct instruction of ``datasets`` once, in large batches, into the
    encoder's cache (the loop then only looks them up); returns how many there were."""
    from torch.utils.data import Subset

    texts: dict[str, None] = {}
    for dataset in datasets:
        indices = dataset.indices if isinstance(dataset, Subset) else range(len(dataset))
        base = dataset.dataset if isinstance(dataset, Subset) else dataset
        for index in indices:
            for text in base.instruction_texts(int(index)):
                texts[text] = None
    unique = list(texts)
    for start in range(0, len(unique), chunk):
        encoder.encode(unique[start : start + chunk])
    return len(unique)


def _log(path: Path, row: dict[str, float]) -> None:
    new = not path.exists()
    with open(path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=LOG_FIELDS, extrasaction="ignore")
        if new:
            writer.writeheader()
        writer.writerow(row)


def _tensorboard(out: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard is optional
        return None
    return SummaryWriter(str(out / "tensorboard"))


PROG = "python -m policies.train"
DESCRIPTION = """Train a grasp model (GraspMamba, its no-fusion ablation, GR-ConvNet, GG-CNN, or
the generative LGD / LLGD, each with a frozen text encoder) on a Grasp-Anything-layout dataset.

First make a dataset (about 10 min for 10k samples on 2 cores):

  python -m benchmarks.make_dataset --out data/lgrasp --samples 10000 --size 416 --workers 2

then train (writes OUT/last.pt, OUT/best.pt, OUT/log.csv; --resume continues a run):

  python -m policies.train --model graspmamba --data data/lgrasp --out runs/train-graspmamba"""


def main() -> None:
    from lgrasp_env.cli_errors import exit_on_config_error
    from policies.train_checks import check_train_config

    cfg = tyro.cli(TrainConfig, prog=PROG, description=DESCRIPTION)
    with exit_on_config_error(PROG):
        check_train_config(cfg)
    train(cfg)


if __name__ == "__main__":
    main()
