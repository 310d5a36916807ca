"""Training CLI on a tiny Grasp-Anything-layout dataset: checkpoints, logs, exact resume;
and the learned policy built from its checkpoint."""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from resume_check import crash_then_resume

from lgrasp_env.datasets import write_scene, write_split
from lgrasp_env.exceptions import AssetError
from policies.learned_policy import LearnedGraspPolicy
from policies.models import GraspMaps
from policies.text_encoders import build_text_encoder
from policies.train import TrainConfig, train

SIZE = 64
ROOT = Path(__file__).resolve().parent.parent


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _bar_scene(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    x, y = rng.uniform(20, 44, size=2)
    a = rng.uniform(-1.5, 1.5)
    yy, xx = np.mgrid[:SIZE, :SIZE] + 0.5
    along = (xx - x) * math.cos(a) - (yy - y) * math.sin(a)
    across = (xx - x) * math.sin(a) + (yy - y) * math.cos(a)
    bar = (np.abs(along) <= 12) & (np.abs(across) <= 3)
    rgb = np.repeat((bar * 255).astype(np.uint8)[..., None], 3, axis=-1)
    # The grasp closes across the bar: the opening runs along "across".
    return rgb, np.array([[x, y, a + math.pi / 2, 10.0, 6.0]])


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("tiny_ga")
    rng = np.random.default_rng(0)
    stems = []
    for i in range(8):
        rgb, rects = _bar_scene(rng)
        stems += write_scene(
            root, f"{i:08d}", rgb, "a bar", ["bar"], {0: ("pick up the bar", rects)}
        )
    write_split(root, "train", stems[:6])
    write_split(root, "test_seen", stems[6:])
    return root


@pytest.fixture(scope="module")
def encoder():
    return build_text_encoder("minilm")


def _cfg(dataset: Path, out: Path, **kw) -> TrainConfig:
    base = {"model": "grconvnet", "image_size": SIZE, "batch_size": 2, "epochs": 2, "threads": 1,
            "val_split": "test_seen"}  # fmt: skip
    return TrainConfig(data=dataset, out=out, **{**base, **kw})


def test_train_writes_checkpoints_and_resumes_exactly(dataset, encoder, tmp_path):
    straight = tmp_path / "straight"
    best = train(_cfg(dataset, straight), encoder)
    assert set(best) >= {"val_accuracy", "val_loss", "train_loss", "epoch"}
    with open(straight / "log.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["epoch"] for r in rows] == ["1", "2"]
    assert all(math.isfinite(float(r["train_loss"])) for r in rows)
    assert all(r["val_samples"] == "2.0" for r in rows)

    # One encode embeds every instruction up front, then epoch 1 takes 3 train + 1 val
    # encodes; crash in epoch 2's second batch.
    b = crash_then_resume(
        lambda out, **kw: _cfg(dataset, out, **kw), tmp_path / "interrupted", encoder, 7
    )
    a = torch.load(straight / "last.pt", weights_only=False)
    assert (a["epoch"], b["epoch"]) == (2, 2)
    for key, value in a["state_dict"].items():
        torch.testing.assert_close(b["state_dict"][key], value, msg=key)

    ckpt = torch.load(straight / "best.pt", weights_only=False)
    assert ckpt["model"] == "grconvnet" and ckpt["text_encoder"] == "minilm"
    assert ckpt["config"]["image_size"] == SIZE and "optimizer" not in ckpt
    assert ckpt["metrics"]["val_accuracy"] == best["val_accuracy"]


def test_time_boxed_run_continues_exactly(dataset, encoder, tmp_path):
    straight, boxed = tmp_path / "straight", tmp_path / "boxed"
    train(_cfg(dataset, straight), encoder)
    train(_cfg(dataset, boxed, stop_after_epochs=1), encoder)
    with open(boxed / "log.csv") as f:
        assert [r["epoch"] for r in csv.DictReader(f)] == ["1"]
    state = torch.load(boxed / "last.pt", weights_only=False)
    assert (state["epoch"], state["scheduler"]["T_max"]) == (1, 2)  # the 2-epoch schedule
    train(_cfg(dataset, boxed, resume=True), encoder)
    a = torch.load(straight / "last.pt", weights_only=False)["state_dict"]
    b = torch.load(boxed / "last.pt", weights_only=False)["state_dict"]
    for key, value in a.items():
        torch.testing.assert_close(b[key], value, msg=key)


def test_init_from_starts_a_new_schedule_from_another_runs_weights(dataset, encoder, tmp_path):
    from policies.models import build_model
    from policies.train import _model_kwargs, load_init_weights

    first, second = tmp_path / "first", tmp_path / "second"
    train(_cfg(dataset, first, epochs=1), encoder)
    cfg = _cfg(dataset, second, epochs=1, lr=3e-4, init_from=first / "last.pt")
    model = build_model(cfg.model, **_model_kwargs(cfg, encoder.dim))
    chain = load_init_weights(cfg, model)
    source = torch.load(first / "last.pt", weights_only=False)
    assert chain == [source["train_config"]]
    for key, value in source["state_dict"].items():
        torch.testing.assert_close(model.state_dict()[key], value, msg=key)

    train(cfg, encoder)
    state = torch.load(second / "last.pt", weights_only=False)
    assert state["init_chain"] == chain and state["scheduler"]["T_max"] == 1  # its own schedule
    assert state["train_config"]["init_from"] == str(first / "last.pt")
    with pytest.raises(ValueError, match="same architecture"):
        load_init_weights(dataclasses.replace(cfg, channel_size=8), build_model(
            "grconvnet", **_model_kwargs(dataclasses.replace(cfg, channel_size=8), encoder.dim)
        ))  # fmt: skip
    with pytest.raises(ValueError, match="holds a 'grconvnet'"):
        load_init_weights(dataclasses.replace(cfg, model="ggcnn"), model)
    with pytest.raises(AssetError, match="no checkpoint at"):
        load_init_weights(dataclasses.replace(cfg, init_from=tmp_path / "none.pt"), model)


def test_init_from_accepts_a_checkpoint_older_than_a_config_field(tmp_path):
    """The committed GraspMamba files predate ``fit_windows``; a run may still start from them."""
    from policies.models import build_model
    from policies.train import load_init_weights

    model = build_model("graspmamba", fusion_dim=16, head="bilinear")
    older = {k: v for k, v in model.config_dict().items() if k != "fit_windows"}
    path = tmp_path / "older.pt"
    torch.save(
        {"model": "graspmamba", "config": older, "state_dict": model.state_dict(),
         "train_config": {"model": "graspmamba"}}, path,
    )  # fmt: skip
    cfg = TrainConfig(data=tmp_path, out=tmp_path / "run", model="graspmamba", init_from=path)
    assert load_init_weights(cfg, build_model("graspmamba", fusion_dim=16, head="bilinear"))
    for changed in ({"fit_windows": True}, {"head": "bilinear-half"}):
        other = build_model("graspmamba", fusion_dim=16, **{"head": "bilinear", **changed})
        with pytest.raises(ValueError, match="same architecture"):
            load_init_weights(cfg, other)


def test_holdout_validation_takes_whole_training_scenes(dataset, encoder, tmp_path):
    from policies.data import holdout_scenes

    stems = [f"{scene:08d}_{obj}" for scene in range(20) for obj in range(3)]
    kept, held = holdout_scenes(stems, 0.1)
    held_scenes = {s.split("_")[0] for s in held}
    assert len(held_scenes) == 2 and len(held) == 6 and len(kept) == 54
    assert held_scenes.isdisjoint(s.split("_")[0] for s in kept)  # no image on both sides
    assert holdout_scenes(stems[::-1], 0.1)[1] == held[::-1]  # depends on the scenes only
    assert holdout_scenes(stems, 0.1, seed=1)[1] != held
    with pytest.raises(ValueError, match=r"in \(0, 1\)"):
        holdout_scenes(stems, 1.0)
    with pytest.raises(ValueError, match="--val-split"):
        holdout_scenes(stems[:3], 0.5)  # one scene: nothing left to train on

    # The default validation: one of the six single-sample training scenes, no test split.
    best = train(_cfg(dataset, tmp_path / "run", epochs=1, val_split="holdout"), encoder)
    assert best["val_samples"] == 1.0
    assert TrainConfig(data=dataset, out=tmp_path).val_split == "holdout"


def test_empty_splits_are_named(dataset, encoder, tmp_path):
    import pickle

    from benchmarks.score_models import ScoreConfig, score

    empty = tmp_path / "empty.obj"
    empty.write_bytes(pickle.dumps([]))
    with pytest.raises(ValueError, match="validation split .*empty.obj.*no samples"):
        train(_cfg(dataset, tmp_path / "run", val_split=str(empty)), encoder)
    train(_cfg(dataset, tmp_path / "run", epochs=1), encoder)
    cfg = ScoreConfig(data=dataset, models=(str(tmp_path / "run" / "best.pt"),))
    with pytest.raises(ValueError, match="split .*empty.obj.*no samples"):
        score(dataclasses.replace(cfg, splits=("test_seen", str(empty))))


def test_resume_without_checkpoint_names_the_file(dataset, encoder, tmp_path):
    with pytest.raises(AssetError, match="last.pt"):
        train(_cfg(dataset, tmp_path / "empty", resume=True), encoder)


def test_cli_trains_graspmamba_and_policy_acts(dataset, tmp_path):
    out = tmp_path / "gm"
    cmd = [sys.executable, "-m", "policies.train", "--model", "graspmamba", "--data", str(dataset)]
    cmd += ["--out", str(out), "--epochs", "1", "--batch-size", "3", "--image-size", str(SIZE)]
    cmd += ["--fusion-dim", "32", "--threads", "1"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    result = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "epoch 1:" in result.stdout + result.stderr

    policy = LearnedGraspPolicy.from_checkpoint(out / "best.pt")
    assert policy.name == "graspmamba" and policy.image_size == SIZE
    obs = {
        "rgb": np.zeros((48, 80, 3), np.uint8),
        "depth": np.ones((48, 80), np.float32),
        "instruction": "pick up the bar",
    }
    action = policy.act(obs)
    assert action.shape == (5,) and action.dtype == np.float32
    assert 0 <= action[0] < 80 and -16 <= action[1] < 64 and action[3] > 0
    assert 1 <= len(policy.act_topk(obs, 3)) <= 3
    assert len(policy.act_batch([obs, obs])) == 2


class _BrightSpot(torch.nn.Module):
    """Quality = the input's brightness: the best grasp is wherever the image is brightest."""

    def forward(self, image, text):
        pos = image[:, :3].mean(dim=1, keepdim=True)
        pos = pos / pos.amax(dim=(2, 3), keepdim=True)
        one = torch.ones_like(pos)
        return GraspMaps(pos, one, 0 * one, 0.5 * one)


def test_policy_maps_rectangles_back_to_observation_pixels(encoder):
    policy = LearnedGraspPolicy(_BrightSpot(), encoder, "bright", image_size=SIZE)
    rgb = np.zeros((100, 60, 3), np.uint8)  # portrait: padded 20 px left and right
    rgb[58:63, 43:48] = 255  # centre (45.5, 60.5) in continuous pixels
    grasp = policy.predict([{"rgb": rgb, "instruction": "anything"}])[0][0]
    assert grasp.x == pytest.approx(45.5, abs=1.6) and grasp.y == pytest.approx(60.5, abs=1.6)
    assert grasp.angle == pytest.approx(0.0, abs=1e-6)
    assert grasp.width == pytest.approx(0.5 * 150 * 100 / SIZE, rel=1e-3)
    assert grasp.height == pytest.approx(grasp.width / 2, rel=1e-6)


def test_missing_checkpoint_is_named(tmp_path):
    with pytest.raises(AssetError, match="nothing.pt"):
        LearnedGraspPolicy.from_checkpoint(tmp_path / "nothing.pt")


def test_export_card_and_scores_describe_the_trained_model(dataset, encoder, tmp_path):
    import json

    import tyro

    from benchmarks.score_models import ScoreConfig, harmonic_mean, score
    from policies.export_checkpoint import ExportConfig, export

    run = tmp_path / "run"
    train(_cfg(dataset, run, epochs=1, positive_weight=20.0, min_zoom=1.0), encoder)
    scores = score(
        ScoreConfig(data=dataset, models=(str(run / "best.pt"),), splits=("test_seen", "train"))
    )
    (row,) = scores
    assert (row["n_seen"], row["n_unseen"]) == (2, 6)
    assert row["h"] == pytest.approx(harmonic_mean(row["seen"], row["unseen"]))
    assert harmonic_mean(0.6, 0.4) == pytest.approx(0.48) and harmonic_mean(0.0, 0.0) == 0.0
    assert row["seen_with_fallback"] >= row["seen"]  # a fallback can only add hits
    row["model"] = "grconvnet"
    (tmp_path / "scores.json").write_text(json.dumps([row]))

    cfg = ExportConfig(run=run, name="grconvnet", scores=tmp_path / "scores.json")
    cfg = dataclasses.replace(cfg, checkpoint_dir=tmp_path / "ckpts")
    with pytest.raises(AssetError, match="manifest.jsonl"):
        export(cfg)  # a hand-made layout is not a generated dataset: no fingerprint
    (dataset / "manifest.jsonl").write_text('{"id": "0"}\n')
    (dataset / "dataset_config.json").write_text("{}\n")
    original = "ab" * 32
    try:
        with pytest.raises(ValueError, match="--regeneration-of must be a sha256"):
            export(dataclasses.replace(cfg, regeneration_of="4bce075b"))
        assert not list((tmp_path / "ckpts").glob("*"))  # refused before anything is written
        target = export(dataclasses.replace(cfg, regeneration_of=original, data_note="why"))
    finally:
        (dataset / "manifest.jsonl").unlink()
        (dataset / "dataset_config.json").unlink()
    card = json.loads(target.with_suffix(".json").read_text())
    assert card["test_metric"]["seen"] == row["seen"] and len(card["data"]["sha256"]) == 64
    assert (card["data"]["regeneration_of"], card["data"]["note"]) == (original, "why")
    # The recorded command rebuilds the configuration the checkpoint was trained with.
    args = card["train_command"].split()[3:]
    rebuilt = tyro.cli(TrainConfig, args=args)
    assert card["train_commands"] == [card["train_command"]]  # one stage: no --init-from
    stored = torch.load(target, weights_only=False)["train_config"]
    assert {k: str(v) if isinstance(v, Path) else v for k, v in vars(rebuilt).items()} == stored
    with pytest.raises(ValueError, match="graspmamba"):
        export(dataclasses.replace(cfg, name="graspmamba"))  # the run holds a grconvnet


def test_bf16_training_learns_and_keeps_fp32_weights(dataset, encoder, tmp_path):
    from policies.train import _autocast

    out = tmp_path / "bf16"
    train(_cfg(dataset, out, epochs=2, precision="bf16", lr=3e-3), encoder)
    with open(out / "log.csv") as f:
        losses = [float(r["train_loss"]) for r in csv.DictReader(f)]
    assert all(math.isfinite(v) for v in losses) and losses[1] < losses[0]
    state = torch.load(out / "last.pt", weights_only=False)
    assert all(
        v.dtype == torch.float32 for v in state["state_dict"].values() if v.is_floating_point()
    )
    with pytest.raises(ValueError, match="precision must be fp32 or bf16"):
        _autocast(_cfg(dataset, out, precision="fp16"))


def test_training_speed_times_the_old_and_the_lean_pipeline(dataset):
    from benchmarks.models.training_speed import TrainingSpeedConfig, main

    cfg = TrainingSpeedConfig(
        data=dataset, batches=1, warmup=1, batch_size=2, image_size=SIZE,
        rows=("jpeg", "cache+fast"),
    )  # fmt: skip
    rows = main(cfg)
    assert [r["row"] for r in rows] == ["jpeg", "cache+fast"]
    assert all(float(r["samples_per_cpu_s"]) > 0 and float(r["ms_step"]) > 0 for r in rows)
    # The old pipeline embeds instructions as batches meet them, the new one all up front.
    assert rows[0]["text_precompute_s"] == 0
    assert float(rows[1]["text_precompute_s"]) > 0
    with pytest.raises(ValueError, match="valid rows: jpeg, cache, cache"):
        main(dataclasses.replace(cfg, rows=("jpeg", "cache+fp8")))
    with pytest.raises(ValueError, match="only graspmamba models"):
        main(dataclasses.replace(cfg, model="ggcnn", rows=("cache+fast",)))
