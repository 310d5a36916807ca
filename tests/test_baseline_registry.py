"""The paper's baselines: registered, outside the default run, loadable from committed
checkpoints whose cards carry the household training record, and a clear error naming the
train command when a checkpoint is missing."""

from __future__ import annotations

import json

import pytest

import policies
from lgrasp_env.exceptions import AssetError

BASELINES = ("cliport", "clip-fusion", "maskgrasp", "det-seg-refine", "lgd", "llgd")


@pytest.mark.parametrize("name", BASELINES)
def test_registered_outside_the_default_run(name):
    assert name in policies.available_policies()
    assert name not in policies.default_policies()
    assert policies.checkpoint_path(name).name == f"{name}.pt"


@pytest.mark.parametrize("name", BASELINES)
def test_missing_checkpoint_names_the_train_command(name, tmp_path, monkeypatch):
    monkeypatch.setattr(policies, "CHECKPOINT_DIR", tmp_path)  # a checkout without the file
    with pytest.raises(AssetError, match=f"python -m policies.train --model {name} "):
        policies.load(name)


@pytest.mark.parametrize("name", BASELINES)
def test_committed_card_records_the_household_training(name):
    path = policies.checkpoint_path(name)
    if not path.is_file():
        pytest.skip(f"{name}.pt is not committed yet")
    card = json.loads(path.with_suffix(".json").read_text())
    # The baselines were trained beside the RGB household models (65,088 samples each).
    rgb = policies.checkpoint_path("graspmamba-rgb").with_suffix(".json")
    graspmamba = json.loads(rgb.read_text())
    assert card["policy"] == name and card["size_mb"] <= 20
    # The same household data, or a regeneration of it with the same command (named so).
    household = graspmamba["data"]["sha256"]
    assert household in (card["data"]["sha256"], card["data"].get("regeneration_of"))
    stage1, stage2 = card["train_commands"]
    assert f"--model {name} " in stage1 and "--epochs 1" in stage1
    assert "--init-from" in stage2 and "--max-batches 2200" in stage2
    assert 0 <= card["test_metric"]["h"] <= 1 and card["test_metric"]["n_unseen"] > 0
