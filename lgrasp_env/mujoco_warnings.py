"""MuJoCo's warnings go to Python's ``logging`` (logger ``"mujoco"``), not to stdout and a
``MUJOCO_LOG.TXT`` in the current directory (which dirtied the checkout a run started in).

Physics warnings are still counted in ``MjData.warning``, which the executor reads; this only
changes where the text goes. A handler the user installed first is left alone.
"""

from __future__ import annotations

import logging

LOGGER = logging.getLogger("mujoco")


def route_mujoco_warnings() -> None:
    """Install the handler once per process (cheap to call again)."""
    import mujoco

    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_log_warning)


def _log_warning(message: str) -> None:
    LOGGER.warning("MuJoCo warning: %s", message.strip())
