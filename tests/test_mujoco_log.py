"""MuJoCo warnings during a run go to logging (stderr), never to ./MUJOCO_LOG.TXT or stdout,
and the log file is not part of the repository."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_warnings_leave_no_log_file_in_the_working_directory(tmp_path: Path) -> None:
    script = textwrap.dedent(
        """
        import gymnasium as gym, mujoco, numpy as np
        import lgrasp_env
        env = gym.make("LangGrasp-Single-v0")
        env.reset(seed=0)
        u = env.unwrapped
        u.data.ctrl[0] = np.nan  # a physics warning, as a NaN action used to cause
        mujoco.mj_step(u.scene.model, u.data)
        print("BADCTRL", u.data.warning[mujoco.mjtWarning.mjWARN_BADCTRL].number)
        """
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    result = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env,
                            capture_output=True, text=True, timeout=120)  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    assert "BADCTRL 1" in result.stdout  # still counted where the executor reads it
    assert "WARNING" not in result.stdout and "Nan, Inf" not in result.stdout
    assert "MuJoCo warning: Nan, Inf or huge value in CTRL" in result.stderr
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(), reason="no git")
def test_the_log_file_is_untracked_and_ignored() -> None:
    tracked = subprocess.run(["git", "ls-files", "MUJOCO_LOG.TXT"], cwd=ROOT,
                             capture_output=True, text=True)  # fmt: skip
    assert tracked.stdout.strip() == ""
    ignored = subprocess.run(["git", "check-ignore", "-q", "MUJOCO_LOG.TXT"], cwd=ROOT)
    assert ignored.returncode == 0
