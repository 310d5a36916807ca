"""No silent non-grasps: a learned model that finds no grasp above its threshold acts at a
sane opening, says so, and a failed episode is recorded as ``low_confidence``."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch

from benchmarks.running.episode_runner import LOW_CONFIDENCE, EpisodeRunner, EpisodeTask
from policies.learned_policy import FALLBACK_OPENING, LearnedGraspPolicy
from policies.models import GraspMaps


class _Flat(torch.nn.Module):
    """A network that sees nothing: quality ``level`` everywhere, a 1-pixel width map."""

    def __init__(self, level: float):
        super().__init__()
        self.level = level

    def forward(self, image, text):
        q = torch.full_like(image[:, :1], self.level)
        q[:, :, 40, 50] += 0.01  # one best pixel
        one = torch.ones_like(q)
        return GraspMaps(q, one, 0 * one, one / 64)


@pytest.fixture(scope="module")
def encoder():
    from policies.text_encoders import build_text_encoder

    return build_text_encoder("minilm")


def _obs() -> dict[str, Any]:
    fx = 300.0
    return {
        "rgb": np.zeros((128, 128, 3), np.uint8),
        "depth": np.full((128, 128), 0.6, np.float32),
        "instruction": "pick up the mug",
        "intrinsics": np.array([[fx, 0, 64], [0, fx, 64], [0, 0, 1.0]]),
    }


def test_below_threshold_acts_at_the_fallback_opening_and_says_so(encoder) -> None:
    policy = LearnedGraspPolicy(_Flat(0.05), encoder, "flat", image_size=128)
    action = policy.act(_obs())
    assert policy.last_decision["confident"] is False
    assert action[0] == pytest.approx(50.5) and action[1] == pytest.approx(40.5)
    assert action[3] == pytest.approx(FALLBACK_OPENING * 300.0 / 0.6)  # 70 mm at 0.6 m
    assert action[4] == pytest.approx(action[3] / 2)


def test_confident_peaks_keep_their_own_width(encoder) -> None:
    policy = LearnedGraspPolicy(_Flat(0.9), encoder, "flat", image_size=128)
    action = policy.act(_obs())
    assert policy.last_decision["confident"] is True
    assert action[3] == pytest.approx(150.0 / 64, rel=1e-3)  # the map's own (tiny) width


class LowConfidencePolicy:
    """Grasps empty table far from everything, and says it was not sure."""

    name = "unsure"

    def reset(self, env: Any) -> None:
        self.last_decision = {"confident": False}

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        return np.array([4.0, 4.0, 0.0, 20.0, 10.0], dtype=np.float32)


def test_runner_records_a_failed_unsure_episode_as_low_confidence() -> None:
    runner = EpisodeRunner(policy_specs={"unsure": f"{__file__}:LowConfidencePolicy"})
    try:
        record = runner.run(EpisodeTask("LangGrasp-Single-v0", "primitives", "all", "unsure", 3))
    finally:
        runner.close()
    assert record["success"] is False
    assert record["failure_reason"] == LOW_CONFIDENCE
    assert record["env_failure_reason"] in ("missed", "collision", "invalid_grasp")
    assert record["policy_info"] == {"confident": False}
