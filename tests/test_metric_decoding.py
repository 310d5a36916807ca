"""The rectangle metric reads a model's maps at the quality peak (as GR-ConvNet's code does),
whatever reading the policy acts with, so the cards' scores keep their meaning."""

from __future__ import annotations

from pathlib import Path

import torch

from benchmarks.score_models import ScoreConfig, score_split
from policies.learned_policy import LearnedGraspPolicy
from policies.models import GraspMaps
from tests.tiny_grasp_dataset import write_bar_dataset


class _Bar(torch.nn.Module):
    """Quality = the image's brightness: a peak on each bar."""

    def forward(self, image, text):
        q = image[:, :1].clamp(min=0)
        one = torch.ones_like(q)
        return GraspMaps(q, one, 0 * one, one / 6)


class _Encoder:
    def encode(self, texts):
        return torch.zeros(len(texts), 384)


def test_the_metric_decodes_at_the_peak_for_a_policy_that_acts_at_the_region(
    tmp_path: Path, monkeypatch
):
    import policies.models.grasp_decoding as decoding

    data = write_bar_dataset(tmp_path / "bars")
    policy = LearnedGraspPolicy(_Bar(), _Encoder(), "bar", image_size=64)
    assert policy.decode.centre == policy.fallback.centre == "region"
    seen = []
    real = decoding.decode_output

    def spy(model, output, num_grasps=1, config=None):
        seen.append(config.centre)
        return real(model, output, num_grasps, config)

    monkeypatch.setattr(decoding, "decode_output", spy)
    result = score_split(policy, data, "test_seen", ScoreConfig(data=data, threads=1))
    assert result["n"] == 2 and seen and set(seen) == {"peak"}
