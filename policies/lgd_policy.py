"""LGDPolicy: a generative grasp model (LGD or LLGD) behind the policy protocol.

Preprocessing, the mapping back to observation pixels and the low-confidence fallback are
``LearnedGraspPolicy``'s; only the prediction differs: K grasp vectors are sampled per image
and ranked (``policies.models.lgd``). Sampling is seeded by the observation itself (a hash of
its RGB bytes and instruction), so an episode gets the same action on every rerun, in every
process, and a batch gives each observation what it would get alone.

A prediction is *confident* when the attention mask under the best sample's centre is above
``min_attention`` (relative to a uniform mask); otherwise it is executed at least
``FALLBACK_OPENING`` wide and ``last_decision`` says so, as for the map models.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np

from lgrasp_env.grasp import Grasp
from policies.learned_policy import DEFAULT_CENTRE, LearnedGraspPolicy


def observation_seed(obs: dict[str, Any]) -> int:
    """A 63-bit seed from the observation's RGB bytes, shape and instruction."""
    rgb = np.ascontiguousarray(np.asarray(obs["rgb"]))
    digest = hashlib.sha256(str(rgb.shape).encode())
    digest.update(rgb.tobytes())
    digest.update(str(obs.get("instruction", "")).encode())
    return int.from_bytes(digest.digest()[:8], "little") >> 1


class LGDPolicy(LearnedGraspPolicy):
    """``act(obs)`` -> the best-ranked sampled rectangle; ``act_topk`` -> the K best."""

    sample_steps: int | None = None  # None: the model's default (LGD 16, LLGD 1)
    num_samples: int | None = None  # None: the model's default K
    min_attention: float = 1.0

    @classmethod
    def from_checkpoint(  # type: ignore[override]
        cls,
        path: str | Path,
        device: str = "cpu",
        text_encoder: Any = None,
        threads: int | None = 1,
        sha256: str | None = None,
        sample_steps: int | None = None,
        num_samples: int | None = None,
        centre: str = DEFAULT_CENTRE,
    ) -> LGDPolicy:
        """As ``LearnedGraspPolicy.from_checkpoint``; ``sample_steps`` / ``num_samples``
        override the model's sampling defaults. ``centre`` is accepted for the common
        interface only: sampled grasps have no quality map whose peak or region to read."""
        if centre != DEFAULT_CENTRE:
            raise ValueError(
                f"centre={centre!r}: {Path(path).name} samples its grasps (lgd/llgd), so there "
                "is no quality map to read at a peak; leave centre at its default"
            )
        policy = super().from_checkpoint(path, device, text_encoder, threads, sha256)
        if not getattr(policy.model, "generative", False):
            raise ValueError(f"{path} holds a {policy.name!r}, not a generative (lgd/llgd) model")
        for field, value in (("sample_steps", sample_steps), ("num_samples", num_samples)):
            if value is not None and (not isinstance(value, int) or value < 1):
                raise ValueError(f"{field} must be an integer >= 1, got {value!r}")
        policy.sample_steps, policy.num_samples = sample_steps, num_samples
        return policy  # type: ignore[return-value]

    def network_grasps(
        self, images: Any, texts: Any, seeds: list[int], k: int = 1
    ) -> tuple[list[list[Grasp]], list[bool]]:
        """Ranked grasps in network pixels for preprocessed ``images`` and encoded ``texts``,
        and whether each is confident; each image sampled with its own seed."""
        import torch

        generators = [torch.Generator().manual_seed(int(s)) for s in seeds]
        model_k = max(k, self.num_samples or self.model.config.num_samples)
        samples = self.model.sample(
            images.to(self.device), texts.to(self.device), model_k, self.sample_steps, generators
        )
        from policies.models.lgd_grasp_vector import decode_vectors

        rects = decode_vectors(samples.vectors[:, :k], images.shape[-1]).cpu().double().numpy()
        grasps = [[Grasp(*(float(v) for v in row)) for row in rows] for rows in rects]
        confident = [float(a) > self.min_attention for a in samples.attention[:, 0]]
        return grasps, confident

    def _ranked_grasps(
        self, images: Any, text: Any, observations: list[dict[str, Any]], k: int
    ) -> tuple[list[list[Grasp]], list[bool]]:
        """The base policy's hook: sampled grasps, each image seeded by its observation."""
        return self.network_grasps(images, text, [observation_seed(o) for o in observations], k)


__all__ = ["LGDPolicy", "observation_seed"]
