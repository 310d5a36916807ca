"""The main command's first hour: plan before work, resume into the same folder, command
history, the reference of the paired tests, a readable chart and mp4 videos."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from benchmarks.report import plot_success, summary_markdown
from benchmarks.run import RunConfig
from benchmarks.running.run_plan import default_out

ROOT = Path(__file__).resolve().parent.parent
ENVS = ["LangGrasp-Single-v0", "LangGrasp-Cluttered-v0"]


def test_default_out_is_the_same_for_the_same_command():
    a = default_out(RunConfig(policies=("oracle", "random")))
    assert a == default_out(RunConfig(policies=("oracle", "random"), episodes=100))
    assert a != default_out(RunConfig(policies=("oracle",)))
    assert a != default_out(RunConfig(policies=("oracle", "random"), seed=1))
    assert a.parent == Path("runs") and a.name.startswith("primitives-all-seed0-")


def test_rerun_resumes_into_the_same_folder_and_keeps_the_history(tmp_path: Path):
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    command = [sys.executable, "-m", "benchmarks.run", "--policies", "oracle",
               "--envs", "LangGrasp-Single-v0", "--episodes", "1", "--verify", "0",
               "--no-gallery"]  # fmt: skip
    first = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True)
    assert first.returncode == 0, first.stderr[-2000:]
    (folder,) = (tmp_path / "runs").iterdir()
    plan = first.stderr.split("episodes:")[0]  # printed before the progress bar
    assert "1 policies x 1 envs x 1 episodes (seeds 0-0) = 1 episodes" in plan
    assert f"output:   runs/{folder.name}/" in plan and "--episodes 100" in plan

    second = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True)
    assert second.returncode == 0, second.stderr[-2000:]
    assert f"resuming runs/{folder.name}: 1 of 1 episodes already done" in second.stderr
    assert list((tmp_path / "runs").iterdir()) == [folder]
    header = json.loads((folder / "run.json").read_text())
    assert [h["episodes_done_at_start"] for h in header["history"]] == [0, 1]
    assert all(h["finished_utc"] for h in header["history"])
    assert header["privileged_policies"] == ["oracle"]


def _records(outcomes: dict[tuple[str, str], list[bool]]) -> list[dict]:
    return [
        {"env_id": env, "policy": policy, "seed": seed, "success": ok,
         "failure_reason": None if ok else "missed", "timings": {}}
        for (policy, env), column in outcomes.items()
        for seed, ok in enumerate(column)
    ]  # fmt: skip


def test_paired_tests_use_the_best_fair_policy_or_the_chosen_reference():
    outcomes = {
        ("oracle", ENVS[0]): [True] * 10,
        ("graspmamba", ENVS[0]): [True] * 8 + [False] * 2,
        ("ggcnn", ENVS[0]): [True] * 3 + [False] * 7,
    }
    records, policies = _records(outcomes), ["oracle", "graspmamba", "ggcnn"]
    text = summary_markdown(records, policies, ENVS[:1], "t", privileged=("oracle",))
    assert "| Single | graspmamba | oracle | 0 | 2 | 0.500 |" in text
    assert "| Single | graspmamba | ggcnn | 5 | 0 | 0.062 |" in text
    assert "best non-privileged policy" in text
    chosen = summary_markdown(records, policies, ENVS[:1], "t", reference="ggcnn")
    assert "| Single | ggcnn | graspmamba | 0 | 5 | 0.062 |" in chosen
    assert "chosen with --reference" in chosen


def test_chart_has_a_title_and_no_empty_right_side(tmp_path: Path):
    from PIL import Image

    outcomes = {(p, e): [True] * 6 + [False] * 4 for p in ("oracle", "random") for e in ENVS}
    path = tmp_path / "success.png"
    plot_success(path, _records(outcomes), ["oracle", "random"], ENVS, "primitives/all, 10 ep")
    pixels = np.asarray(Image.open(path).convert("RGB")).astype(int)
    bar_rows = pixels[100:370]  # the plot area: bars in the palette colours
    coloured = np.where((np.abs(bar_rows - bar_rows.mean(axis=2, keepdims=True)) > 40).any(2))[1]
    width = pixels.shape[1]
    # The groups fill the width: white only for the axis margin and one group gap each side.
    left_white, right_white = coloured.min(), width - 1 - coloured.max()
    assert right_white < 0.2 * width and abs(left_white - right_white) < 40
    title_rows = pixels[8:30]
    assert (title_rows < 100).any()  # the title is drawn


@pytest.mark.skipif(
    not any(__import__("importlib.util").util.find_spec(m) for m in ("imageio", "moviepy")),
    reason="needs imageio or moviepy",
)
def test_video_of_an_episode_is_an_mp4_of_the_motion_with_a_caption(tmp_path: Path):
    import imageio.v2 as imageio

    from benchmarks.reporting.episode_video import FPS, save_videos
    from benchmarks.running.episode_runner import EpisodeRunner, EpisodeTask

    runner = EpisodeRunner()
    record = runner.run(EpisodeTask("LangGrasp-Single-v0", "primitives", "all", "oracle", 1))
    runner.close()
    (path,) = save_videos(tmp_path, [record], 1, quiet=True)
    reader = imageio.get_reader(path)
    frames = reader.count_frames()
    width, height = reader.get_meta_data()["size"]
    assert width >= 480 and height >= 480
    assert frames / FPS > 2.0  # the motion (about 4 s) plus a held last frame
    first, middle = reader.get_data(0), reader.get_data(frames // 2)
    assert not np.array_equal(first[:, width // 2 :], middle[:, width // 2 :])  # the arm moved
    assert (first[:50] > 128).any()  # the caption band carries text
