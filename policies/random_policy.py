"""RandomPolicy: a uniformly random rectangle in the image (the chance-level floor)."""

from __future__ import annotations

from typing import Any

import numpy as np


class RandomPolicy:
    """Centre uniform over the image, angle uniform in [-π/2, π/2), opening uniform in
    [10, 60] % of the image width, jaw size a third of it. Seeded from the env's episode
    seed at ``reset`` so runs are reproducible."""

    name = "random"

    def __init__(self, seed: int = 0) -> None:
        self.seed = seed
        self._rng = np.random.default_rng(seed)

    def reset(self, env: Any) -> None:
        # Derive the stream from the env's own generator state: same episode, same action.
        state = env.unwrapped.np_random.bit_generator.state["state"]
        self._rng = np.random.default_rng([self.seed, int(state["state"]) % 2**63])

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        height, width = obs["rgb"].shape[:2]
        opening = self._rng.uniform(0.1, 0.6) * width
        return np.array(
            [
                self._rng.uniform(0, width - 1),
                self._rng.uniform(0, height - 1),
                self._rng.uniform(-np.pi / 2, np.pi / 2),
                opening,
                opening / 3,
            ],
            dtype=np.float32,
        )
