"""make_dataset with the real env: layout, splits, determinism across workers, kill + resume."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import lgrasp_env
from benchmarks.data.scene_workers import RETRY_SEED_OFFSET
from benchmarks.make_dataset import MakeDatasetArgs, make_dataset, plan_scene
from lgrasp_env.datasets import read_manifest, read_sample, read_split
from lgrasp_env.exceptions import LGraspError
from lgrasp_env.metrics import evaluate_predictions
from lgrasp_env.paths import PROJECT_ROOT

_REGISTERED = "LangGrasp-Cluttered-v0" in gym.registry and "LangGrasp-Single-v0" in gym.registry
pytestmark = pytest.mark.skipif(not _REGISTERED, reason="the LangGrasp envs are not registered")
assert lgrasp_env  # imported for its env registration

SMALL = {"samples": 10, "size": 96, "single_fraction": 0.3, "seed": 7, "shard_size": 4}
SMALL.update(test_seen_fraction=0.25, test_unseen_fraction=0.25)


def _args(out: Path, **overrides) -> MakeDatasetArgs:
    return MakeDatasetArgs(out=out, **{**SMALL, **overrides})


def _snapshot(root: Path) -> dict[str, bytes]:
    """Every file of the dataset by relative path (the config is the same by construction)."""
    return {
        str(p.relative_to(root)): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name != "dataset_config.json"
    }


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reference")
    summary = make_dataset(_args(out))
    assert summary["samples"] >= SMALL["samples"] and summary["new_samples"] == summary["samples"]
    return out


def test_layout_splits_and_loader(reference) -> None:
    records = read_manifest(reference)
    assert [r["index"] for r in records] == list(range(len(records)))
    stems = [s for r in records for s in r["samples"]]
    assert len(stems) == len(set(stems)) >= SMALL["samples"]
    total_before_last = len(stems) - len(records[-1]["samples"])
    assert total_before_last < SMALL["samples"]  # the shortest prefix of scenes, no more
    for r in records:
        task = plan_scene(_args(reference), r["index"])
        assert (r["split"], r["env_id"]) == (task.split, task.env_id)
        assert (r["seed"] - task.env_seed) % RETRY_SEED_OFFSET == 0  # a retry keeps its own seed
        assert r["shard"] == r["index"] // SMALL["shard_size"] and r["image_size"] == 96
    # Splits: train + test_seen on seen objects, test_unseen on unseen ones, all disjoint.
    by_split = {name: read_split(reference, name) for name in ("train", "test_seen", "test_unseen")}
    assert sorted(sum(by_split.values(), [])) == sorted(stems)
    assert read_split(reference, "seen") == sorted(by_split["train"] + by_split["test_seen"])
    assert read_split(reference, "unseen") == by_split["test_unseen"]
    objects = {split: set() for split in ("seen", "unseen")}
    for r in records:
        objects[r["object_split"]].update(r["object_ids"])
        assert r["object_split"] == ("unseen" if r["split"] == "test_unseen" else "seen")
    assert not objects["seen"] & objects["unseen"]
    # Labels read back as rectangles inside the image, with instructions.
    sample = read_sample(reference, stems[0])
    assert len(sample.rectangles) >= 1 and sample.instruction
    assert np.all((sample.rectangles[:, :2] >= 0) & (sample.rectangles[:, :2] < 96))
    # Ground truth scores 1.0 against itself under the metric.
    gts = [read_sample(reference, s).rectangles for s in stems]
    assert evaluate_predictions([g[0] for g in gts], gts) == 1.0

    from policies.data import GraspAnythingDataset

    ds = GraspAnythingDataset(reference, "train", image_size=64, use_depth=True)
    item = ds[0]
    assert item["image"].shape == (4, 64, 64) and float(item["pos"].sum()) > 0


def test_a_scene_regenerates_from_its_manifest_line(reference) -> None:
    record = next(r for r in read_manifest(reference) if r["samples"])
    env = gym.make(
        record["env_id"],
        object_set=record["object_set"],
        object_split=record["object_split"],
        image_size=record["image_size"],
        randomize=True,
    )
    env.reset(seed=record["seed"])
    scene = env.unwrapped.describe_scene()
    env.close()
    assert [r["object_id"] for r in scene] == record["object_ids"]
    for stem in record["samples"]:
        sample = read_sample(reference, stem)
        expected = np.array([g.to_action() for g in scene[sample.object_index]["rectangles"]])
        np.testing.assert_allclose(sample.rectangles, expected, atol=1e-4)
        assert sample.instruction == scene[sample.object_index]["instruction"]


def test_two_processes_give_the_same_files(reference, tmp_path) -> None:
    make_dataset(_args(tmp_path, workers=2))
    assert _snapshot(tmp_path) == _snapshot(reference)


def test_the_main_process_loads_the_object_sets_before_the_workers(tmp_path) -> None:
    """A pool's workers find every set of the mixture already loaded (and so built and cached)
    here; one inline renderer loads them itself, when its first scene needs them."""
    from benchmarks.data.scene_workers import SceneExecutor
    from lgrasp_env.datasets.object_mixture import training_object_set

    training_object_set.cache_clear()
    inline = SceneExecutor(_args(tmp_path, object_set="scanned+primitives"))
    inline.drain()
    assert training_object_set.cache_info().currsize == 0
    pool = SceneExecutor(_args(tmp_path, object_set="scanned+primitives", workers=2))
    try:
        assert training_object_set.cache_info().currsize == 2
    finally:
        pool.drain()


def test_stop_and_resume_gives_the_same_files(reference, tmp_path) -> None:
    first = make_dataset(_args(tmp_path, max_scenes=2))
    assert first["scenes"] == 2
    # A scene rendered but never listed in the manifest (a crash before its line) is an orphan.
    (tmp_path / "image" / "00000099.jpg").write_bytes(b"partial")
    (tmp_path / "grasp_label_positive" / "00000099_0.pt").write_bytes(b"partial")
    second = make_dataset(_args(tmp_path))
    assert second["removed_orphans"] == 2 and second["new_scenes"] == second["scenes"] - 2
    assert _snapshot(tmp_path) == _snapshot(reference)
    # A rerun of a complete dataset does nothing; changed content settings are refused.
    assert make_dataset(_args(tmp_path))["new_scenes"] == 0
    with pytest.raises(LGraspError, match="size: 96 -> 128"):
        make_dataset(_args(tmp_path, size=128))


def test_killed_subprocess_then_rerun_completes_exactly(reference, tmp_path) -> None:
    cmd = [sys.executable, "-m", "benchmarks.make_dataset", "--out", str(tmp_path)]
    for key, value in SMALL.items():
        cmd += [f"--{key.replace('_', '-')}", str(value)]
    path = os.pathsep.join(p for p in (str(PROJECT_ROOT), os.environ.get("PYTHONPATH")) if p)
    env = {**os.environ, "PYTHONPATH": path}
    proc = subprocess.Popen(
        cmd,
        cwd=PROJECT_ROOT,
        env=env,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    manifest = tmp_path / "manifest.jsonl"
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if manifest.exists() and manifest.read_text().count("\n") >= 2:
                break
            time.sleep(0.05)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # the whole group: workers die mid-scene too
        proc.wait()
    killed_at = len(read_manifest(tmp_path))
    assert 2 <= killed_at < len(read_manifest(reference))  # really cut short
    summary = make_dataset(_args(tmp_path))
    assert summary["new_scenes"] == summary["scenes"] - killed_at
    assert _snapshot(tmp_path) == _snapshot(reference)


@pytest.mark.slow
def test_ray_backend_gives_the_same_files(reference, tmp_path) -> None:
    pytest.importorskip("ray")
    make_dataset(_args(tmp_path, workers=2, backend="ray"))
    assert _snapshot(tmp_path) == _snapshot(reference)
