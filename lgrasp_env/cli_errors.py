"""Configuration errors of the command-line tools: one line on stderr, exit status 2.

A CLI checks its whole configuration before doing any work and raises ``ConfigError`` (or
another ``LGraspError`` such as ``UnknownNameError``) with a message that names the problem
and the valid choices. ``exit_on_config_error`` turns those into ``error: <message>`` and exit
status 2 (argparse's status for bad usage), without a traceback; set ``LGRASP_TRACEBACK=1`` to
see it anyway.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

from lgrasp_env.exceptions import LGraspError

USAGE_EXIT_STATUS = 2
TRACEBACK_VAR = "LGRASP_TRACEBACK"


class ConfigError(LGraspError, ValueError):
    """A command-line configuration that cannot run: a bad count, a missing folder, ..."""


def one_line(error: BaseException) -> str:
    """The error's message on one line (continuation lines joined with ' ')."""
    text = str(error).strip() or type(error).__name__
    return " ".join(line.strip() for line in text.splitlines() if line.strip())


@contextmanager
def exit_on_config_error(prog: str) -> Iterator[None]:
    """Inside: an ``LGraspError`` prints ``prog: error: <message>`` and exits with status 2."""
    try:
        yield
    except LGraspError as error:
        if os.environ.get(TRACEBACK_VAR):
            raise
        print(f"{prog}: error: {one_line(error)}", file=sys.stderr)
        raise SystemExit(USAGE_EXIT_STATUS) from None


def require(condition: bool, field: str, message: str) -> None:
    """Raise ``ConfigError('<field> <message>')`` unless ``condition``."""
    if not condition:
        raise ConfigError(f"{field} {message}")
