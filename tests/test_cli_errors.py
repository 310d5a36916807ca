"""Every configuration error of the CLIs: one line on stderr, exit status 2, nothing written.

Each case runs the real command in a fresh process (as a user would) from an empty folder."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

RUN_CASES = {
    "unknown object set": (["--object-set", "scaned"], "Did you mean 'scanned'?"),
    "unknown split": (["--object-split", "sene"], "Did you mean 'seen'?"),
    "unknown policy": (["--policies", "graspmaba"], "Did you mean 'graspmamba'?"),
    "zero episodes": (["--episodes", "0"], "--episodes must be >= 1 (got 0)"),
    "negative workers": (["--workers", "-1"], "--workers must be >= 0"),
    "negative videos": (["--videos", "-1"], "--videos must be >= 0"),
    "negative seed": (["--seed", "-3"], "--seed must be >= 0"),
    "unknown env": (["--envs", "LangGrasp-Singel-v0"], "Did you mean 'LangGrasp-Single-v0'?"),
    "reference not run": (
        ["--policies", "oracle", "--reference", "random"],
        "unknown reference policy (--reference; one of --policies) 'random'. Valid choices: oracle",
    ),
    "missing policy file": (["--policies", "nowhere.py:Policy"], "no such file"),
}


def _run(
    args: list[str], cwd: Path, extra_env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, **(extra_env or {}))
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    env.setdefault("MUJOCO_GL", "egl")
    env.pop("LGRASP_TRACEBACK", None)
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=120
    )


def _assert_one_line_exit_2(result: subprocess.CompletedProcess[str], prog: str, text: str):
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"{prog}: error: ") and text in lines[0], lines[0]
    assert result.stdout == ""


@pytest.mark.parametrize("case", sorted(RUN_CASES))
def test_benchmark_config_error_is_one_line_exit_2_nothing_written(case: str, tmp_path: Path):
    args, text = RUN_CASES[case]
    result = _run(["benchmarks.run", *args, "--out", "out"], tmp_path)
    _assert_one_line_exit_2(result, "python -m benchmarks.run", text)
    assert list(tmp_path.iterdir()) == []


def test_benchmark_default_out_config_error_writes_no_runs_folder(tmp_path: Path):
    result = _run(["benchmarks.run", "--object-set", "scaned"], tmp_path)
    from lgrasp_env.objects.object_set import object_set_names

    choices = ", ".join(object_set_names())  # every registered set, procedural included
    _assert_one_line_exit_2(result, "python -m benchmarks.run", f"Valid choices: {choices}")
    assert not (tmp_path / "runs").exists()


def test_benchmark_missing_scanned_objects_is_one_line_exit_2(tmp_path: Path):
    objects = tmp_path / "no-objects"
    result = _run(
        ["benchmarks.run", "--object-set", "scanned", "--out", "out"],
        tmp_path,
        {"LGRASP_OBJECTS": str(objects)},
    )
    _assert_one_line_exit_2(result, "python -m benchmarks.run", f"root {objects} does not exist")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "data, text",
    [
        ("missing", "--data missing: no such folder; make a dataset first"),
        (".", "not a Grasp-Anything-layout dataset (no split/ folder)"),
    ],
)
def test_train_config_error_is_one_line_exit_2_no_out_folder(data: str, text: str, tmp_path):
    result = _run(["policies.train", "--data", data, "--out", "train-out"], tmp_path)
    _assert_one_line_exit_2(result, "python -m policies.train", text)
    assert list(tmp_path.iterdir()) == []


def test_train_help_is_fast_names_the_module_and_the_first_step(tmp_path: Path):
    result = _run(["policies.train", "--help"], tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("usage: python -m policies.train")
    assert "python -m benchmarks.make_dataset" in result.stdout
    # Importing the CLI (all --help needs) must not import torch: seconds on a cold disk.
    code = "import sys, policies.train; print('torch' in sys.modules)"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.strip() == "False", out.stderr


@pytest.mark.parametrize(
    ("args", "text"),
    [
        (["--object-set", "scanned:0+primitives"], "weight of 'scanned' must be > 0, got 0.0"),
        (["--object-set", "scaned+primitives"], "Did you mean 'scanned'?"),
        (["--object-set", "primitives", "--workers", "0"], "workers, samples, shard_size"),
    ],
)
def test_make_dataset_config_errors_are_one_line_exit_2(tmp_path: Path, args, text):
    result = _run(["benchmarks.make_dataset", "--out", "data", *args], tmp_path)
    _assert_one_line_exit_2(result, "python -m benchmarks.make_dataset", text)
    assert list(tmp_path.iterdir()) == []  # nothing written
