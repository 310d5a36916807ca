"""Gymnasium registration of the suite's versioned env ids."""

from __future__ import annotations

ENV_IDS = ("LangGrasp-Single-v0", "LangGrasp-Cluttered-v0")
_ENTRY_POINTS = {
    "LangGrasp-Single-v0": "lgrasp_env.envs.single_object_env:SingleObjectEnv",
    "LangGrasp-Cluttered-v0": "lgrasp_env.envs.cluttered_env:ClutteredEnv",
}


def register_envs() -> None:
    import gymnasium

    for env_id, entry_point in _ENTRY_POINTS.items():
        if env_id not in gymnasium.registry:
            # One grasp per episode: the env terminates itself; no step limit is needed.
            gymnasium.register(id=env_id, entry_point=entry_point, disable_env_checker=True)
