"""The object build pool survives a parent that already runs native threads (torch, tqdm).

A forked child inherits locks held by the parent's other threads; coacd's threaded code then
deadlocks in it. This goes through the CLI path a first-time scanned run takes.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

from tests.test_scanned_pipeline import write_textured_box

PROJECT = Path(__file__).resolve().parents[1]


def test_build_cli_with_torch_threads_running_does_not_hang(tmp_path):
    root = tmp_path / "objects"
    write_textured_box(root / "test_box")
    write_textured_box(root / "other_box")
    script = textwrap.dedent(
        f"""
        import runpy, sys, threading
        import torch
        torch.set_num_threads(2)
        torch.randn(512, 512) @ torch.randn(512, 512)  # torch's intra-op pool now exists
        from tqdm import tqdm
        bar = tqdm(total=1, mininterval=0.01)  # and tqdm's monitor thread
        sys.argv = ["build_cli", "--root", {str(root)!r}, "--workers", "2",
                    "--only", "test_box", "other_box", "--build.density", "400"]
        runpy.run_module("lgrasp_env.objects.scanned.build_cli", run_name="__main__", alter_sys=True)
        """
    )
    env = {**os.environ, "LGRASP_CACHE": str(tmp_path / "cache"), "PYTHONPATH": str(PROJECT)}
    # Own session, so a hung build's pool children are killed with it.
    process = subprocess.Popen(
        [sys.executable, "-c", script],
        cwd=PROJECT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        stdout, stderr = process.communicate(timeout=180)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        raise AssertionError("the object build hung (forked pool workers deadlocked)") from None
    assert process.returncode == 0, stderr[-2000:]
    assert "2 objects (0 from cache, 2 graspable)" in stdout
    entries = list((tmp_path / "cache" / "scanned").iterdir())
    assert len(entries) == 2
