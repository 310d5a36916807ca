"""Gymnasium registration of the suite's versioned env ids.

``-v1`` is ``-v0`` with ``layout="packed"``: convex table footprints kept apart and rest
judged by each object's fastest point. A flat box whose contacts rock it at ~0.03 rad/s
(``hope_butter``, ``hope_cookies``) never passes ``-v0``'s per-component test, so ``-v0``
scenes leave such poses out and spend ~60 % of their settling on layouts rejected for it;
``-v1`` keeps them and packs elongated objects as densely as a person sets them down. Its
scenes differ from ``-v0``'s for the same seed, so results of the two are not comparable;
``-v0`` stays as it is.
"""

from __future__ import annotations

ENV_IDS = (
    "LangGrasp-Single-v0",
    "LangGrasp-Cluttered-v0",
    "LangGrasp-Single-v1",
    "LangGrasp-Cluttered-v1",
)
_SINGLE = "lgrasp_env.envs.single_object_env:SingleObjectEnv"
_CLUTTERED = "lgrasp_env.envs.cluttered_env:ClutteredEnv"
# id -> (entry point, the kwargs that define the version; a user's kwargs override them)
_REGISTRY: dict[str, tuple[str, dict[str, str]]] = {
    "LangGrasp-Single-v0": (_SINGLE, {}),
    "LangGrasp-Cluttered-v0": (_CLUTTERED, {}),
    "LangGrasp-Single-v1": (_SINGLE, {"layout": "packed"}),
    "LangGrasp-Cluttered-v1": (_CLUTTERED, {"layout": "packed"}),
}


def register_envs() -> None:
    import warnings

    import gymnasium

    # -v0 is not deprecated (every published table is -v0; -v1 is another scene distribution),
    # so Gymnasium's "out of date, consider upgrading" on each make of a -v0 id would mislead.
    warnings.filterwarnings(
        "ignore",
        message=r".*The environment LangGrasp-\w+-v0 is out of date",
        category=DeprecationWarning,
    )
    for env_id, (entry_point, kwargs) in _REGISTRY.items():
        if env_id not in gymnasium.registry:
            # One grasp per episode: the env terminates itself; no step limit is needed.
            gymnasium.register(
                id=env_id, entry_point=entry_point, kwargs=kwargs, disable_env_checker=True
            )
