"""RandomPolicy: a uniformly random rectangle in the image (the chance-level floor)."""

from __future__ import annotations

from typing import Any

import numpy as np


class RandomPolicy:
    """Centre uniform over the image, angle uniform in [-π/2, π/2), opening uniform in
    [10, 60] % of the image width, jaw size a third of it.

    Reproducible wherever it runs: the benchmark runner (and the policy server) hand it the
    episode seed through ``seed_episode`` before ``reset``, so the same episode gets the same
    action in-process, in a worker or behind ``benchmarks.policy_server`` (which passes no
    env). Driven by hand without that hook, ``reset(env)`` derives the stream from the env's
    generator state instead.
    """

    name = "random"

    def __init__(self, seed: int = 0) -> None:
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._episode_seed: int | None = None

    def seed_episode(self, seed: int) -> None:
        self._episode_seed = int(seed)

    def reset(self, env: Any) -> None:
        if self._episode_seed is not None:
            self._rng = np.random.default_rng([self.seed, self._episode_seed])
            self._episode_seed = None
        elif env is not None:
            # Same episode (same env generator state), same action.
            state = env.unwrapped.np_random.bit_generator.state["state"]
            self._rng = np.random.default_rng([self.seed, int(state["state"]) % 2**63])
        # Neither: the stream simply continues (still seeded by ``seed``).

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
