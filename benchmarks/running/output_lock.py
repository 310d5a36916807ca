"""One writer per output folder: an exclusive ``flock`` on ``OUT/.lock`` for a run's lifetime.

Two runs appending to the same ``episodes.jsonl`` would each rewrite it from their own records
at the end, silently dropping the other's. The lock is the kernel's, so a run killed with
``kill -9`` releases it; the file keeps who holds it (pid, host, command) for the refusal.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import sys
import time
from pathlib import Path
from typing import Any

from lgrasp_env.exceptions import LGraspError

LOCK_FILE = ".lock"


class OutputInUseError(LGraspError):
    """Another live process is writing this output folder."""


class OutputLock:
    """Holds ``DIR/.lock`` exclusively from construction until ``release()``."""

    def __init__(self, out_dir: str | os.PathLike[str]):
        self.path = Path(out_dir) / LOCK_FILE
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd: int | None = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _describe(_read_holder(self._fd))
            os.close(self._fd)
            self._fd = None
            raise OutputInUseError(
                f"{self.path.parent} is being written by another run ({holder}); wait for it, "
                "or give this run another --out"
            ) from None
        holder = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "command": " ".join(sys.argv),
            "since_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, (json.dumps(holder) + "\n").encode(), 0)

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        if self._fd is not None:
            os.ftruncate(self._fd, 0)
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


def _read_holder(fd: int) -> dict[str, Any]:
    try:
        return json.loads(os.pread(fd, 4096, 0).decode() or "{}")
    except (OSError, ValueError):
        return {}


def _describe(holder: dict[str, Any]) -> str:
    if not holder:
        return "holder unknown"
    return (
        f"pid {holder.get('pid')} on {holder.get('host')} since {holder.get('since_utc')}: "
        f"{holder.get('command')}"
    )
