"""Broken, tampered and crafted checkpoints: errors name the file, a flipped byte is caught by
the card's sha256, and a pickle that would run code is refused without running it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

import policies
from lgrasp_env.exceptions import AssetError
from policies.checkpoint_file import file_sha256
from policies.learned_policy import LearnedGraspPolicy

NAME = "grconvnet"  # the smallest committed checkpoint


@pytest.fixture()
def checkpoint_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A copy of the committed checkpoint and its card, loaded through ``policies.load``."""
    source = policies.checkpoint_path(NAME)
    assert source is not None
    shutil.copy(source, tmp_path / source.name)
    shutil.copy(source.with_suffix(".json"), tmp_path / f"{NAME}.json")
    monkeypatch.setattr(policies, "CHECKPOINT_DIR", tmp_path)
    return tmp_path


def test_intact_copy_loads(checkpoint_dir: Path) -> None:
    assert policies.load(NAME).name == NAME


def test_flipped_byte_is_refused_by_the_card_sha256(checkpoint_dir: Path) -> None:
    path = checkpoint_dir / f"{NAME}.pt"
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01  # inside the weights: torch would load and act on it
    path.write_bytes(bytes(data))
    with pytest.raises(AssetError, match=rf"{path}.*does not match its card: sha256"):
        policies.load(NAME)


def test_missing_card_is_named(checkpoint_dir: Path) -> None:
    (checkpoint_dir / f"{NAME}.json").unlink()
    with pytest.raises(AssetError, match=rf"no card {checkpoint_dir / NAME}\.json.*export"):
        policies.load(NAME)


@pytest.mark.parametrize("damage", ["truncated", "garbage", "empty"])
def test_unreadable_checkpoint_names_the_file(checkpoint_dir: Path, damage: str) -> None:
    path = checkpoint_dir / f"{NAME}.pt"
    data = path.read_bytes()
    path.write_bytes(
        {"truncated": data[: len(data) // 3], "garbage": b"\x00not a checkpoint" * 50,
         "empty": b""}[damage]
    )  # fmt: skip
    with pytest.raises(AssetError, match=rf"checkpoint {path} is unreadable"):
        LearnedGraspPolicy.from_checkpoint(path)  # no card check: the reader itself
    card = json.loads((checkpoint_dir / f"{NAME}.json").read_text())
    card["sha256"] = file_sha256(path)  # a card that matches it
    (checkpoint_dir / f"{NAME}.json").write_text(json.dumps(card))
    with pytest.raises(AssetError, match=rf"checkpoint {path} is unreadable"):
        policies.load(NAME)


class _RunsCode:
    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (self.marker, "pwned"))


def test_crafted_pickle_is_refused_without_running_code(tmp_path: Path) -> None:
    import torch

    marker = tmp_path / "marker.txt"
    path = tmp_path / "crafted.pt"
    torch.save({"model": "grconvnet", "payload": _RunsCode(marker)}, path)
    with pytest.raises(
        AssetError, match=rf"checkpoint {path} holds objects other than tensors.*refused"
    ):
        LearnedGraspPolicy.from_checkpoint(path)
    assert not marker.exists()


def test_export_writes_the_sha256_the_loader_checks(checkpoint_dir: Path) -> None:
    from policies.checkpoint_file import card_sha256

    path = checkpoint_dir / f"{NAME}.pt"
    assert card_sha256(path) == file_sha256(path)
