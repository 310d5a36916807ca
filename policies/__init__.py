"""Grasp policies behind one protocol (``policies.policy.Policy``) and a registry of names.

``load(name)`` builds a registered policy: the privileged ``oracle``, the ``random`` baseline,
and the learned rectangle predictors (``graspmamba``, ``graspmamba-nofusion``, ``grconvnet``,
``ggcnn``; ``cliport``, ``clip-fusion``, ``maskgrasp``, ``det-seg-refine`` and the generative ``lgd`` and ``llgd`` once trained)
from their committed checkpoints. Imports are deferred, so ``import policies`` pulls in neither
MuJoCo nor torch.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lgrasp_env.exceptions import AssetError, UnknownNameError
from policies.policy import Policy

CHECKPOINT_DIR = Path(__file__).resolve().parent / "checkpoints"


@dataclass(frozen=True)
class PolicyEntry:
    """Where a registered policy lives: ``module:attr``, plus a checkpoint for learned ones."""

    target: str
    checkpoint: str | None = None  # file name under policies/checkpoints/
    description: str = ""
    default: bool = True  # part of a benchmark run that names no policies


_REGISTRY: dict[str, PolicyEntry] = {
    "oracle": PolicyEntry(
        "policies.oracle_policy:OraclePolicy", description="privileged ground-truth grasps"
    ),
    "random": PolicyEntry("policies.random_policy:RandomPolicy", description="uniform rectangles"),
    "graspmamba": PolicyEntry(
        "policies.learned_policy:LearnedGraspPolicy", "graspmamba.pt", "GraspMamba (Nguyen 2024)"
    ),
    "graspmamba-nofusion": PolicyEntry(
        "policies.learned_policy:LearnedGraspPolicy",
        "graspmamba-nofusion.pt",
        "GraspMamba without the hierarchical language fusion",
    ),
    "grconvnet": PolicyEntry(
        "policies.learned_policy:LearnedGraspPolicy", "grconvnet.pt", "GR-ConvNet + text"
    ),
    "ggcnn": PolicyEntry("policies.learned_policy:LearnedGraspPolicy", "ggcnn.pt", "GG-CNN + text"),
    # Baselines without a committed checkpoint yet: outside the default run until they have one.
    "cliport": PolicyEntry(
        "policies.learned_policy:LearnedGraspPolicy",
        "cliport.pt",
        "CLIPort-style two-stream pick attention",
        default=False,
    ),
    "clip-fusion": PolicyEntry(
        "policies.learned_policy:LearnedGraspPolicy",
        "clip-fusion.pt",
        "CLIP-Fusion: text cross-attention over GR-ConvNet proposals",
        default=False,
    ),
    "maskgrasp": PolicyEntry(
        "policies.learned_policy:LearnedGraspPolicy",
        "maskgrasp.pt",
        "MaskGrasp: a predicted target mask gates and guides the grasp maps",
        default=False,
    ),
    "det-seg-refine": PolicyEntry(
        "policies.learned_policy:LearnedGraspPolicy",
        "det-seg-refine.pt",
        "Det-Seg-Refine: instance segmentation, text-to-instance matching, grasp refinement",
        default=False,
    ),
}
# The generative baselines run when named (``load`` names the train command while their
# checkpoint is missing); like cliport and clip-fusion they stay out of the default run, so
# the default run's cost and rows do not change as baselines land.
for _name, _description in (
    ("lgd", "LGD: language-driven grasp diffusion (Vuong 2024)"),
    ("llgd", "LLGD: lightweight consistency-model LGD (Nguyen 2024)"),
):
    _REGISTRY[_name] = PolicyEntry(
        "policies.lgd_policy:LGDPolicy",
        f"{_name}.pt",
        _description,
        default=False,
    )


# "depth-long" before "depth" so that trained_model removes it whole.
VARIANT_SUFFIXES = ("primitives", "rgb", "lean", "scenes", "depth-long", "depth")


def _register_variant(base: str, suffix: str, note: str) -> None:
    """``BASE-SUFFIX``: another checkpoint of a registered model, for comparisons only."""
    _REGISTRY[f"{base}-{suffix}"] = PolicyEntry(
        "policies.learned_policy:LearnedGraspPolicy",
        f"{base}-{suffix}.pt",
        f"{_REGISTRY[base].description or base}, {note}",
        default=False,
    )


def _register_alias(base: str, suffix: str) -> None:
    """``BASE-SUFFIX``: a former name of ``base``'s own checkpoint (scripts keep working)."""
    entry = _REGISTRY[base]
    _REGISTRY[f"{base}-{suffix}"] = PolicyEntry(
        entry.target, entry.checkpoint, f"{entry.description}, as {base}", default=False
    )


# The four defaults are trained on the household data with depth as a fourth input channel,
# scene batches and a 100,056-sample budget (the -depth recipe with twice the second stage;
# they were NAME-depth-long, names kept as aliases). Beside them, for comparisons and not in
# the default benchmark run: the same architectures trained on the primitives dataset only,
# and on the household data from RGB with 65,088 samples (the defaults before, NAME-rgb);
# GraspMamba and its ablation in the lean CPU architecture (head bilinear-half, fitted
# windows), with the quarter head on scene batches (-scenes), and that with depth (-depth).
for _name in ("graspmamba", "graspmamba-nofusion", "grconvnet", "ggcnn"):
    _register_variant(_name, "primitives", "trained on primitives only")
    _register_variant(_name, "rgb", "household RGB, 65,088 samples (the defaults before depth)")
    _register_alias(_name, "depth-long")
for _name in ("graspmamba", "graspmamba-nofusion"):
    _register_variant(_name, "lean", "lean architecture (2.5x faster training)")
    _register_variant(
        _name, "scenes", "lean with the quarter head, trained on scene batches (4.5x faster)"
    )
    _register_variant(_name, "depth", "the -scenes recipe with depth as a fourth input channel")


def available_policies() -> tuple[str, ...]:
    """Registered policy names, in registry order (reference policies first)."""
    return tuple(_REGISTRY)


def default_policies() -> tuple[str, ...]:
    """The registered policies a benchmark run takes when it names none."""
    return tuple(name for name, entry in _REGISTRY.items() if entry.default)


def checkpoint_path(name: str) -> Path | None:
    """The checkpoint a registered learned policy loads, or None for non-learned ones."""
    entry = _entry(name)
    return None if entry.checkpoint is None else CHECKPOINT_DIR / entry.checkpoint


def load(name: str, **kwargs: Any) -> Policy:
    """Build the policy registered as ``name``; ``kwargs`` go to its constructor.

    Raises ``UnknownNameError`` (listing the valid names) for an unknown name and
    ``AssetError`` naming the missing file and the train command when a learned policy's
    checkpoint is absent, and naming the file when it is unreadable or does not match the
    sha256 of its card (``NAME.json``).
    """
    entry = _entry(name)
    if entry.checkpoint is None:
        return _import_attr(entry.target)(**kwargs)
    path = CHECKPOINT_DIR / entry.checkpoint
    if not path.is_file():
        raise AssetError(
            f"policy {name!r} needs its checkpoint {path}, which does not exist. "
            f"Train it with `python -m policies.train --model {trained_model(name)} --data DATA "
            f"--out runs/train-{name}` and publish it with `python -m policies.export_checkpoint "
            f"--run runs/train-{name} --name {name}`, or load "
            "another checkpoint with policies.learned_policy.LearnedGraspPolicy.from_checkpoint."
        )
    from policies.checkpoint_file import card_sha256

    # A committed checkpoint loads only if it is the file its card describes.
    kwargs.setdefault("sha256", card_sha256(path))
    return _import_attr(entry.target).from_checkpoint(path, **kwargs)


def load_checkpoint(path: str | Path, **kwargs: Any) -> Policy:
    """A learned policy from any ``policies.train`` checkpoint or exported file (one not
    committed under a name, e.g. ``runs/NAME/best.pt``); the class follows the model it holds
    (LGD / LLGD sample, the others decode maps). ``kwargs`` go to ``from_checkpoint``."""
    from policies.checkpoint_file import read_checkpoint

    path = Path(path)
    if not path.is_file():
        raise AssetError(f"checkpoint {path.resolve()} does not exist")
    model = read_checkpoint(path).get("model")
    if model in ("lgd", "llgd"):
        target = "policies.lgd_policy:LGDPolicy"
    else:
        target = "policies.learned_policy:LearnedGraspPolicy"
    return _import_attr(target).from_checkpoint(path, **kwargs)


def trained_model(name: str) -> str:
    """The ``policies.train --model`` a registered learned policy was trained as: its name
    without a variant suffix (training data ``-primitives``, inputs ``-rgb`` and ``-depth``,
    architecture ``-lean``, recipe ``-scenes``, the defaults' former name ``-depth-long``)."""
    for suffix in VARIANT_SUFFIXES:
        name = name.removesuffix(f"-{suffix}")
    return name


def _entry(name: str) -> PolicyEntry:
    if name not in _REGISTRY:
        raise UnknownNameError("policy", name, _REGISTRY)
    return _REGISTRY[name]


def _import_attr(target: str) -> Any:
    module_name, _, attr = target.partition(":")
    module = importlib.import_module(module_name)
    return getattr(module, attr)


__all__ = [
    "CHECKPOINT_DIR",
    "Policy",
    "available_policies",
    "load_checkpoint",
    "checkpoint_path",
    "default_policies",
    "load",
    "trained_model",
]
