"""CLIP-Fusion baseline: scored GR-ConvNet proposals, the fallback, the frozen proposer, the
loss falls, and a checkpoint round trip through the training pipeline; plus the registry
entries of both baselines."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
from tiny_grasp_dataset import SIZE, write_bar_dataset

from policies.learned_policy import LearnedGraspPolicy
from policies.models import build_model
from policies.models.clip_fusion import ScoredProposals, proposal_labels
from policies.models.grasp_decoding import DecodeConfig, decode_output
from policies.text_encoders import build_text_encoder
from policies.train import TrainConfig, train

TEXT_DIM = 24


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _small(**extra) -> torch.nn.Module:
    torch.manual_seed(0)
    kwargs = {"text_dim": TEXT_DIM, "image_size": 64, "proposer": {"channel_size": 8}}
    return build_model("clip-fusion", **{**kwargs, "num_proposals": 6, "dim": 32, **extra})


def test_scores_k_proposals_and_decodes_the_best():
    model = _small(proposal_threshold=-1e9).eval()  # every peak is a candidate
    image, text = torch.randn(2, 3, 64, 64), torch.randn(2, TEXT_DIM)
    with torch.no_grad():
        out = model(image, text)
    assert isinstance(out, ScoredProposals)
    assert out.boxes.shape == (2, 6, 5) and out.scores.shape == out.valid.shape == (2, 6)
    assert out.fallback.tolist() == [0.0, 0.0] and out.valid.sum() >= 2
    grasps = decode_output(model, out, 3, DecodeConfig())
    for i, ranked in enumerate(grasps):
        scores = [float(out.scores[i, j]) for j in range(6) if out.valid[i, j] > 0]
        assert len(ranked) == min(3, len(scores))
        best = int(torch.argmax(out.scores[i]))
        assert ranked[0].x == pytest.approx(float(out.boxes[i, best, 0]))
    with torch.no_grad():  # the text reaches the scores through the scorer's cross-attention
        model.proposer.y_flatten[-2].weight.zero_()  # (the proposer's own text input: off)
        model.proposer.y_flatten[-2].bias.zero_()
        out = model(image, text)
        other = model(image, torch.randn(2, TEXT_DIM) * 3)
    assert torch.equal(other.boxes, out.boxes) and not torch.allclose(other.scores, out.scores)
    with torch.no_grad(), torch.autocast("cpu", torch.bfloat16):  # --precision bf16
        assert torch.isfinite(model(image, text).scores.float()).all()


def test_no_peak_gives_the_proposers_best_pixel_as_a_fallback():
    model = _small().eval()
    with torch.no_grad():
        model.proposer.pos_output.bias.fill_(-50.0)  # nothing passes the threshold
        out = model(torch.randn(1, 3, 64, 64), torch.randn(1, TEXT_DIM))
    assert out.fallback.tolist() == [1.0] and out.valid.sum() == 1
    assert decode_output(model, out, 1, DecodeConfig()) == [[]]
    ((grasp,),) = decode_output(model, out, 1, DecodeConfig(fallback_to_argmax=True))
    assert 0 <= grasp.x < 64 and 0 <= grasp.y < 64


def test_a_few_steps_lower_the_loss_and_leave_the_proposer_alone():
    model = _small(proposal_threshold=-1e9)
    image, text = torch.randn(2, 3, 64, 64), torch.randn(2, TEXT_DIM)
    with torch.no_grad():
        first = model(image, text)
    # Ground truth: the 2nd and 4th candidates of each image (as rectangles of the dataset).
    batch = {"grasps": [first.boxes[i, [1, 3]].clone() for i in range(2)]}
    labels = proposal_labels(first, batch["grasps"])
    assert labels[:, 1].tolist() == labels[:, 3].tolist() == [1.0, 1.0]
    before = {k: v.clone() for k, v in model.proposer.state_dict().items()}
    optimizer = torch.optim.AdamW(model.parameters(), lr=3e-3)
    losses = []
    for _ in range(8):
        loss = model.training_loss(model.train()(image, text), batch)["loss"]
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    assert all(p.grad is None for p in model.proposer.parameters())
    assert all(torch.equal(v, before[k]) for k, v in model.proposer.state_dict().items())
    model.eval()
    with torch.no_grad():
        final = model(image, text)
    assert float(model.training_loss(final, batch)["loss"]) < 0.5 * losses[0], losses
    # The best-scored candidate matches the ground truth (1 and 3, or one overlapping them).
    assert all(labels[i, int(torch.argmax(final.scores[i]))] == 1 for i in range(2))


def test_bad_config_names_the_field():
    with pytest.raises(ValueError, match="num_proposals must be in 1..256"):
        build_model("clip-fusion", num_proposals=0)
    with pytest.raises(ValueError, match="proposer must not set"):
        build_model("clip-fusion", proposer={"image_size": 64})


def test_training_pipeline_and_checkpoint_round_trip(tmp_path):
    data = write_bar_dataset(tmp_path / "data")
    encoder = build_text_encoder("minilm")
    base = {"data": data, "image_size": SIZE, "batch_size": 2, "epochs": 1, "threads": 1,
            "val_split": "test_seen"}  # fmt: skip
    train(
        TrainConfig(out=tmp_path / "grconvnet", model="grconvnet", channel_size=8, **base), encoder
    )
    proposer = tmp_path / "grconvnet" / "best.pt"
    with pytest.raises(ValueError, match="--image-size is 48 but the proposer"):
        train(
            TrainConfig(
                out=tmp_path / "bad", model="clip-fusion", proposal_checkpoint=proposer,
                **{**base, "image_size": 48},
            ),
            encoder,
        )  # fmt: skip
    cfg = TrainConfig(
        out=tmp_path / "run", model="clip-fusion", proposal_checkpoint=proposer, **base
    )
    best = train(cfg, encoder)
    assert 0.0 <= best["val_accuracy"] <= 1.0 and math.isfinite(best["val_loss"])
    ckpt = torch.load(tmp_path / "run" / "best.pt", weights_only=True)
    grconvnet = torch.load(proposer, weights_only=True)["state_dict"]
    assert all(torch.equal(ckpt["state_dict"][f"proposer.{k}"], v) for k, v in grconvnet.items())
    first = LearnedGraspPolicy.from_checkpoint(tmp_path / "run" / "best.pt", text_encoder=encoder)
    again = LearnedGraspPolicy.from_checkpoint(tmp_path / "run" / "best.pt", text_encoder=encoder)
    assert first.name == "clip-fusion"
    rng = np.random.default_rng(1)
    obs = {"rgb": rng.integers(0, 255, (80, 96, 3), dtype=np.uint8), "instruction": "the bar"}
    action = first.act(obs)
    assert np.array_equal(action, again.act(obs)) and action.shape == (5,)
    # The rectangle metric of benchmarks.score_models reads its output the same way.
    from benchmarks.score_models import ScoreConfig, score

    scored = ScoreConfig(data=data, models=(str(tmp_path / "run" / "best.pt"),), threads=1)
    (row,) = score(dataclasses.replace(scored, splits=("test_seen", "test_seen")))
    assert row["n_seen"] == 2 and row["seen"] == row["unseen"] and 0 <= row["h"] <= 1
    assert 0 <= action[0] < 96 and 0 <= action[1] < 80 and action[3] > 0


def test_score_models_takes_the_baselines_once_they_are_trained(tmp_path):
    from benchmarks.score_models import OPTIONAL_BASELINES, ScoreConfig, _named

    default = ScoreConfig(data=tmp_path)
    assert set(OPTIONAL_BASELINES) <= set(default.models) and _named(default) == ()
    assert _named(ScoreConfig(data=tmp_path, models=("cliport",))) == ("cliport",)


def test_config_checks_name_missing_pretrained_files(tmp_path):
    from lgrasp_env.cli_errors import ConfigError
    from policies.train_checks import check_train_config

    data = write_bar_dataset(tmp_path / "data", scenes=3)
    base = {"data": data, "out": tmp_path / "out", "val_split": "test_seen"}
    absent = tmp_path / "absent.pt"
    with pytest.raises(ConfigError, match=f"--proposal-checkpoint {absent}: no such GR-ConvNet"):
        check_train_config(TrainConfig(model="clip-fusion", proposal_checkpoint=absent, **base))
    with pytest.raises(ConfigError, match=f"--clip-rn50-path {absent}: no such file"):
        check_train_config(TrainConfig(model="cliport", clip_rn50_path=absent, **base))
    check_train_config(TrainConfig(model="cliport", **base))


def test_the_default_proposer_is_the_committed_grconvnet_on_the_same_input():
    import policies
    from policies.checkpoint_file import read_checkpoint
    from policies.train_checks import default_proposer

    assert default_proposer(True) == policies.checkpoint_path("grconvnet")
    assert default_proposer(False) == policies.checkpoint_path("grconvnet-rgb")
    assert read_checkpoint(default_proposer(True)).get("use_depth") is True
    rgb = read_checkpoint(default_proposer(False))
    assert not rgb.get("use_depth")
    # The committed clip-fusion (trained from RGB with the default) froze exactly that one.
    frozen = read_checkpoint(policies.checkpoint_path("clip-fusion"))["state_dict"]
    assert all(
        torch.equal(frozen[f"proposer.{k}"].float(), v.float())
        for k, v in rgb["state_dict"].items()
    )
