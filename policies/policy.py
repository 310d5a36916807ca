"""The policy protocol every grasp policy implements (built-in, learned or plugged in)."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Policy(Protocol):
    """Observation in, one grasp action out.

    ``reset(env)`` is called at the start of every episode, after ``env.reset``. The env is
    handed over so that privileged reference policies (the oracle) can read ground truth;
    learned policies must only use the observation. ``act(obs)`` returns an action for
    ``env.step``: by default a ``Box(5)`` rectangle ``[x, y, angle, width, height]`` in
    pixels (see ``lgrasp_env.Grasp``).
    """

    name: str

    def reset(self, env: Any) -> None: ...

    def act(self, obs: dict[str, Any]) -> np.ndarray: ...
