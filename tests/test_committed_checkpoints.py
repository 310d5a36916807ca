"""The committed checkpoints: each loads by name with no arguments, matches its card, and acts."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

import policies

ARCHITECTURES = ("graspmamba", "graspmamba-nofusion", "grconvnet", "ggcnn")
# The household-trained checkpoints under the architecture's name, the primitives-only ones
# kept beside them, and GraspMamba and its ablation in the lean architecture (and in the lean
# one with the quarter head, trained on scene batches, with and without depth, and with depth
# on a second stage twice as long, as GG-CNN too).
LEARNED = (
    ARCHITECTURES
    + tuple(f"{a}-primitives" for a in ARCHITECTURES)
    + ("graspmamba-lean", "graspmamba-nofusion-lean")
    + ("graspmamba-scenes", "graspmamba-nofusion-scenes")
    + ("graspmamba-depth", "graspmamba-nofusion-depth")
    + ("graspmamba-depth-long", "graspmamba-nofusion-depth-long", "ggcnn-depth-long")
)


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
    if name.endswith(("-depth", "-depth-long")):
        depth = {"scene_batches": True, "use_depth": True}
        if model.startswith("graspmamba"):
            depth["head"] = "bilinear-quarter"
        assert {k: card["train_config"][k] for k in depth} == depth
        assert all("--use-depth" in c for c in card["train_commands"])
    if name.endswith("-depth-long"):
        assert card["train_config"]["epochs"] == 4 and card["train_config"]["max_batches"] == 2200

    policy = policies.load(name, text_encoder=encoder)
    assert policy.name == model
    rng = np.random.default_rng(0)
    obs = {
        "rgb": rng.integers(0, 255, (224, 224, 3), dtype=np.uint8),
        "depth": np.full((224, 224), 0.7, np.float32),
        "instruction": "pick up the red block",
    }
    action = policy.act(obs)
    assert action.shape == (5,) and np.isfinite(action).all()
    assert 0 <= action[0] < 224 and 0 <= action[1] < 224 and action[3] > 0


def test_actions_do_not_depend_on_the_process_thread_count(encoder):
    # Benchmark workers run torch with 1 thread, a serial run (and the reproducibility replay)
    # with the machine's count: the same episode must get the very same action in both.
    import torch

    rng = np.random.default_rng(1)
    obs = {
        "rgb": rng.integers(0, 255, (224, 224, 3), dtype=np.uint8),
        "depth": np.full((224, 224), 0.7, np.float32),
        "instruction": "pick up the small red block",
    }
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
