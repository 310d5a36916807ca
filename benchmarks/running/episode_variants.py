"""Episode variants: the runner's evaluation tracks beside the nominal episode.

``nominal``: the seed's own scene and instruction. ``prompt_swap`` (the grounding test): the
same scene, bit-identical images, the instruction naming another object: a graspable object
of that scene other than the nominal target, one the suite's referring-expression generator
can name uniquely, with a clear ground-truth grasp when one exists, chosen by a generator
seeded from the episode seed, passed as ``env.reset(seed=s, options={"target": name})``.
``randomized`` (the robustness track): the same scene under randomised lights, table
appearance and camera jitter, drawn from their own stream. A record without ``variant``
(older runs) is nominal.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

NOMINAL, PROMPT_SWAP, RANDOMIZED = "nominal", "prompt_swap", "randomized"
VARIANTS = (NOMINAL, PROMPT_SWAP, RANDOMIZED)
# A prompt-swap episode whose scene has no other object that can be named: no pair, kept.
NO_SWAP_TARGET = "no_swap_target"
SWAP_STREAM = 0x5A4  # second key of the swap choice's generator (the first is the seed)


def is_cluttered(env_id: str) -> bool:
    """Whether the env shows several objects (its class is a ClutteredEnv), so a swapped
    instruction can name another one."""
    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    import lgrasp_env  # noqa: F401  (registers the env ids)
    from lgrasp_env.envs.cluttered_env import ClutteredEnv

    entry_point = gym.spec(env_id.rpartition(":")[2]).entry_point
    creator = load_env_creator(entry_point) if isinstance(entry_point, str) else entry_point
    return isinstance(creator, type) and issubclass(creator, ClutteredEnv)


def variant_env_kwargs(task: Any) -> dict[str, Any]:
    """Env constructor arguments of a task's variant, attempts and verdict (none: -v0)."""
    kwargs: dict[str, Any] = {}
    if task.max_attempts > 1:
        kwargs["max_attempts"] = task.max_attempts
    if task.verdict != "standard":
        kwargs["verdict"] = task.verdict
    if task.variant == RANDOMIZED:
        from lgrasp_env.envs.randomization import RandomizationConfig

        # Own stream: the same scene and instruction as the nominal episode.
        kwargs["randomize"] = dataclasses.replace(RandomizationConfig.all_on(), own_stream=True)
    return kwargs


def swap_target(env: Any, seed: int) -> str | None:
    """The instance the swapped instruction names, after ``env.reset(seed=seed)``; None when
    the scene has no other object that can be named."""
    from lgrasp_env.envs.target_override import nameable_targets

    base = env.unwrapped
    others = [
        k for k in nameable_targets(base.data, base.scene, base.candidates)
        if k != base.target_instance
    ]  # fmt: skip
    clear = [k for k in others if any(c.clear for c in base.candidates.get(k, []))]
    pool = clear or others
    if not pool:
        return None
    return pool[int(np.random.default_rng([seed, SWAP_STREAM]).integers(len(pool)))]
