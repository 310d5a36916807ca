"""Reading a grasp-model checkpoint safely: verified against its card, tensors only.

``torch.load(weights_only=False)`` would run whatever code a crafted file pickles, and a
truncated or foreign file would surface as a raw pickle/zip error naming no file. Here every
failure is an ``AssetError`` naming the file; a committed checkpoint must also match the
sha256 in its card (``NAME.json``, written with it by ``policies.export_checkpoint``).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from lgrasp_env.exceptions import AssetError

EXPORT_HINT = "re-export it with `python -m policies.export_checkpoint --run RUN --name NAME`"


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def card_path(checkpoint: Path) -> Path:
    """The card beside a checkpoint: ``NAME.pt`` -> ``NAME.json``."""
    return checkpoint.with_suffix(".json")


def card_sha256(checkpoint: Path) -> str:
    """The sha256 the checkpoint's card records (AssetError if the card is missing or bad)."""
    card = card_path(checkpoint)
    if not card.is_file():
        raise AssetError(f"checkpoint {checkpoint} has no card {card}; {EXPORT_HINT}")
    try:
        digest = json.loads(card.read_text())["sha256"]
    except (ValueError, KeyError, TypeError) as error:
        raise AssetError(f"card {card} has no readable 'sha256' ({error}); {EXPORT_HINT}") from None
    if not isinstance(digest, str) or len(digest) != 64:
        raise AssetError(f"card {card}: 'sha256' is not a sha256 hex digest: {digest!r}")
    return digest


def read_checkpoint(path: str | Path, sha256: str | None = None) -> dict[str, Any]:
    """The checkpoint dict at ``path``, loaded with ``weights_only=True``; with ``sha256``
    the file must hash to it first (nothing is unpickled from a file that does not)."""
    import pickle

    import torch

    path = Path(path)
    if not path.is_file():
        raise AssetError(f"grasp-model checkpoint not found: {path}")
    if sha256 is not None:
        actual = file_sha256(path)
        if actual != sha256:
            raise AssetError(
                f"checkpoint {path} does not match its card: sha256 {actual}, the card says "
                f"{sha256} (a damaged or replaced file); {EXPORT_HINT}"
            )
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        # torch puts the reason on the line starting "WeightsUnpickler error:".
        lines = [ln.strip() for ln in str(error).splitlines() if "WeightsUnpickler" in ln]
        reason = lines[0] if lines else f"{type(error).__name__}: {error}"
        if "Unsupported global" in reason:
            raise AssetError(
                f"checkpoint {path} holds objects other than tensors and plain containers; "
                f"refused to unpickle it (weights_only=True, so no code from it runs): {reason}"
            ) from None
        raise AssetError(
            f"checkpoint {path} is unreadable (truncated, or not a torch checkpoint): {reason}"
        ) from None
    except Exception as error:  # noqa: BLE001  (zip/pickle/EOF errors of a broken file)
        raise AssetError(
            f"checkpoint {path} is unreadable (truncated, or not a torch checkpoint): "
            f"{type(error).__name__}: {error}"
        ) from None
    if not isinstance(ckpt, dict):
        raise AssetError(f"{path} is not a policies.train checkpoint: it holds a {type(ckpt)}")
    return ckpt
