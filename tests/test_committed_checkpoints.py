"""The committed checkpoints: each loads by name with no arguments, matches its card, and acts."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

import policies

ARCHITECTURES = ("graspmamba", "graspmamba-nofusion", "grconvnet", "ggcnn")
# The defaults under the architecture's name (household data with depth, 100,056 samples),
# the primitives-only and household-RGB checkpoints kept beside them, and GraspMamba and its
# ablation in the lean architecture (and in the lean one with the quarter head, trained on
# scene batches, with and without depth).
LEARNED = (
    ARCHITECTURES
    + tuple(f"{a}-primitives" for a in ARCHITECTURES)
    + tuple(f"{a}-rgb" for a in ARCHITECTURES)
    + ("graspmamba-lean", "graspmamba-nofusion-lean")
    + ("graspmamba-scenes", "graspmamba-nofusion-scenes")
    + ("graspmamba-depth", "graspmamba-nofusion-depth")
)
# The defaults' stages: one epoch, then four of 2,200 batches, depth, scene batches.
DEFAULT_RECIPE = {"use_depth": True, "scene_batches": True, "epochs": 4, "max_batches": 2200}


def _random_obs(seed: int, instruction: str) -> dict:
    """A noise image at a flat 0.7 m depth: enough for a policy to act on."""
    rng = np.random.default_rng(seed)
    return {
        "rgb": rng.integers(0, 255, (224, 224, 3), dtype=np.uint8),
        "depth": np.full((224, 224), 0.7, np.float32),
        "instruction": instruction,
    }


@pytest.fixture(scope="module")
def encoder():
    from policies.text_encoders import build_text_encoder

    return build_text_encoder("minilm")


@pytest.mark.parametrize("name", LEARNED)
def test_checkpoint_loads_matches_its_card_and_acts(name, encoder):
    path = policies.checkpoint_path(name)
    assert path is not None and path.is_file(), f"{name}: no committed checkpoint at {path}"
    assert path.stat().st_size <= 20 * 2**20
    card = json.loads(path.with_suffix(".json").read_text())
    assert card["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert (card["policy"], card["file"]) == (name, path.name)
    model = policies.trained_model(name)
    assert card["train_command"].startswith(f"python -m policies.train --model {model} ")
    # Every stage, oldest first; the last one is the run the weights come from.
    assert card["train_commands"][-1] == card["train_command"]
    assert all(
        c.startswith(f"python -m policies.train --model {model} ") for c in card["train_commands"]
    )
    assert len(card["data"]["sha256"]) == 64
    assert {"seen", "unseen", "h"} <= set(card["test_metric"])
    if name.endswith("-lean"):
        lean = {"head": "bilinear-half", "fit_windows": True}
        assert {k: card["train_config"][k] for k in lean} == lean
    if name.endswith("-scenes"):
        scenes = {"head": "bilinear-quarter", "fit_windows": True, "scene_batches": True}
        assert {k: card["train_config"][k] for k in scenes} == scenes
        assert all("--scene-batches" in c for c in card["train_commands"])
    if name.endswith("-depth") or name in ARCHITECTURES:
        depth = {"scene_batches": True, "use_depth": True}
        if model.startswith("graspmamba"):
            depth["head"] = "bilinear-quarter"
        assert {k: card["train_config"][k] for k in depth} == depth
        assert all("--use-depth" in c for c in card["train_commands"])
    if name in ARCHITECTURES:
        assert {k: card["train_config"][k] for k in DEFAULT_RECIPE} == DEFAULT_RECIPE
    if name.endswith("-rgb"):
        assert not card["train_config"]["use_depth"] and card["train_config"]["epochs"] == 2

    policy = policies.load(name, text_encoder=encoder)
    assert policy.name == model
    obs = _random_obs(0, "pick up the red block")
    action = policy.act(obs)
    assert action.shape == (5,) and np.isfinite(action).all()
    assert 0 <= action[0] < 224 and 0 <= action[1] < 224 and action[3] > 0


def test_the_defaults_share_data_and_sample_budget():
    cards = [
        json.loads(policies.checkpoint_path(a).with_suffix(".json").read_text())
        for a in ARCHITECTURES
    ]
    # One dataset: the same hash, or a regeneration of it with the same command (named so).
    original = cards[0]["data"]["sha256"]
    assert all(original in (c["data"]["sha256"], c["data"].get("regeneration_of")) for c in cards)
    for card in cards:
        stage1, stage2 = card["train_commands"]
        assert "--epochs 1 " in stage1 and "--max-batches" not in stage1
        assert "--epochs 4 " in stage2 and "--max-batches 2200 " in stage2
        assert "--lr 0.0005 " in stage2 and "--seed 1 " in stage2
        assert card["train_config"]["batch_size"] == 8


@pytest.mark.parametrize("architecture", ARCHITECTURES)
def test_former_depth_long_names_load_the_defaults(architecture, encoder):
    alias = f"{architecture}-depth-long"
    assert alias in policies.available_policies() and alias not in policies.default_policies()
    assert policies.checkpoint_path(alias) == policies.checkpoint_path(architecture)
    assert policies.trained_model(alias) == architecture
    assert policies.load(alias, text_encoder=encoder).name == architecture


def test_actions_do_not_depend_on_the_process_thread_count(encoder):
    # Benchmark workers run torch with 1 thread, a serial run (and the reproducibility replay)
    # with the machine's count: the same episode must get the very same action in both.
    import torch

    obs = _random_obs(1, "pick up the small red block")
    previous = torch.get_num_threads()
    actions = []
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            policy = policies.load("grconvnet", text_encoder=encoder)
            actions.append(np.stack(policy.act_topk(obs, 5)))
            assert torch.get_num_threads() == threads  # the process setting is restored
    finally:
        torch.set_num_threads(previous)
    np.testing.assert_array_equal(actions[0], actions[1])


def test_policies_act_at_the_region_centre_and_the_peak_on_request(encoder):
    obs = _random_obs(2, "pick up the red block")
    region = policies.load("graspmamba", text_encoder=encoder)
    peak = policies.load("graspmamba", text_encoder=encoder, centre="peak")
    assert (region.decode.centre, region.fallback.centre) == ("region", "region")
    assert (peak.decode.centre, peak.fallback.centre) == ("peak", "peak")
    for policy in (region, peak):
        action = policy.act(obs)
        assert np.isfinite(action).all() and 0 <= action[0] < 224 and 0 <= action[1] < 224
    with pytest.raises(ValueError, match="centre must be one of"):
        policies.load("graspmamba", text_encoder=encoder, centre="middle")
