"""MambaVision backbone: official T layout (parameters, key names), windowing, mixer, loading."""

from __future__ import annotations

import pytest
import torch

from lgrasp_env.exceptions import AssetError, UnknownNameError
from policies.models.mambavision import (
    BACKBONE_CONFIGS,
    MambaVision,
    attention_block_indices,
    backbone_config,
    window_partition,
    window_reverse,
)
from policies.models.selective_scan import selective_scan

BN = ("weight", "bias", "running_mean", "running_var", "num_batches_tracked")
MIXER = ("in_proj.weight", "conv1d_x.weight", "conv1d_z.weight", "x_proj.weight")
MIXER += ("dt_proj.weight", "dt_proj.bias", "A_log", "D", "out_proj.weight")
ATTENTION = ("qkv.weight", "qkv.bias", "proj.weight", "proj.bias")


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def official_t_keys() -> set[str]:
    """The state-dict keys of NVlabs' mamba_vision_T, written out from the design notes."""
    keys = {f"patch_embed.conv_down.{i}.weight" for i in (0, 3)}
    keys |= {f"patch_embed.conv_down.{i}.{b}" for i in (1, 4) for b in BN}
    for level, depth in ((0, 1), (1, 3)):
        for k in range(depth):
            p = f"levels.{level}.blocks.{k}"
            keys |= {f"{p}.{c}.{w}" for c in ("conv1", "conv2") for w in ("weight", "bias")}
            keys |= {f"{p}.{n}.{b}" for n in ("norm1", "norm2") for b in BN}
    # T: stage 3 blocks 0-3 mixers, 4-7 attention; stage 4 blocks 0-1 mixers, 2-3 attention.
    for level, depth, first_attention in ((2, 8, 4), (3, 4, 2)):
        for k in range(depth):
            p = f"levels.{level}.blocks.{k}"
            keys |= {f"{p}.{n}.{w}" for n in ("norm1", "norm2") for w in ("weight", "bias")}
            keys |= {f"{p}.mlp.{f}.{w}" for f in ("fc1", "fc2") for w in ("weight", "bias")}
            keys |= {f"{p}.mixer.{m}" for m in (ATTENTION if k >= first_attention else MIXER)}
    keys |= {f"levels.{i}.downsample.reduction.0.weight" for i in range(3)}
    keys |= {f"norm.{b}" for b in BN} | {"head.weight", "head.bias"}
    return keys


@pytest.fixture(scope="module")
def tiny_t() -> MambaVision:
    return MambaVision(BACKBONE_CONFIGS["T"], num_classes=1000, feature_norm=False)


def test_t_parameter_count_matches_official(tiny_t):
    assert sum(p.numel() for p in tiny_t.parameters()) == 31_794_248


def test_t_state_dict_keys_match_official(tiny_t):
    state = tiny_t.state_dict()
    assert len(state) == 252
    assert set(state) == official_t_keys()
    # Shapes from the notes' mixer table (C = 320: h = 160, R = 20, N = 8).
    assert state["levels.2.blocks.0.mixer.x_proj.weight"].shape == (36, 160)
    assert state["levels.2.blocks.0.mixer.dt_proj.weight"].shape == (160, 20)
    assert state["levels.2.blocks.0.mixer.A_log"].shape == (160, 8)
    assert state["levels.2.blocks.0.mixer.conv1d_x.weight"].shape == (160, 1, 3)
    assert state["levels.3.blocks.3.mixer.qkv.weight"].shape == (1920, 640)
    assert state["patch_embed.conv_down.1.weight"].shape == (32,)
    # Official init: every Linear re-initialised, so the dt bias starts at zero.
    assert torch.count_nonzero(state["levels.2.blocks.0.mixer.dt_proj.bias"]) == 0


def test_attention_rule():
    assert list(attention_block_indices(8)) == [4, 5, 6, 7]
    assert list(attention_block_indices(4)) == [2, 3]
    assert list(attention_block_indices(7)) == [4, 5, 6]
    assert list(attention_block_indices(11)) == [6, 7, 8, 9, 10]
    assert list(attention_block_indices(5)) == [3, 4]


def test_feature_shapes_and_padding():
    model = MambaVision(BACKBONE_CONFIGS["small"]).eval()
    with torch.no_grad():
        feats = model(torch.randn(1, 3, 224, 224))
        assert [tuple(f.shape) for f in feats] == [
            (1, 32, 56, 56),
            (1, 64, 28, 28),
            (1, 128, 14, 14),
            (1, 256, 7, 7),
        ]
        # 320: stage 3 is 20x20, padded to two 14-windows per side, then cropped back.
        feats = model(torch.randn(2, 3, 320, 320))
        assert tuple(feats[2].shape) == (2, 128, 20, 20)
        assert tuple(feats[3].shape) == (2, 256, 10, 10)


def test_fit_windows_changes_nothing_where_the_windows_fit_and_drops_the_padding_where_not():
    torch.manual_seed(0)
    padded = MambaVision(BACKBONE_CONFIGS["small"]).eval()
    fitted = MambaVision(BACKBONE_CONFIGS["small"], fit_windows=True).eval()
    fitted.load_state_dict(padded.state_dict())
    tokens: list[int] = []
    for level in fitted.levels[2:]:
        level.blocks[0].register_forward_pre_hook(lambda _m, args: tokens.append(args[0].shape[1]))
    with torch.no_grad():
        # 224²: the 14x14 and 7x7 maps are one window each either way.
        image = torch.randn(1, 3, 224, 224)
        for a, b in zip(padded(image), fitted(image), strict=True):
            torch.testing.assert_close(a, b)
        assert tokens == [14 * 14, 7 * 7]
        # 128²: 8x8 and 4x4 maps, one unpadded window each instead of 14x14 and 7x7.
        tokens.clear()
        image = torch.randn(1, 3, 128, 128)
        out_padded, out_fitted = padded(image), fitted(image)
        assert tokens == [8 * 8, 4 * 4]
        assert [f.shape for f in out_fitted] == [f.shape for f in out_padded]
        torch.testing.assert_close(out_fitted[1], out_padded[1])  # conv stages: unchanged
        assert not torch.allclose(out_fitted[2], out_padded[2], atol=1e-4)
        # 320²: the 20x20 and 10x10 maps are larger than the windows, which stay 14 and 7.
        tokens.clear()
        fitted(torch.randn(1, 3, 320, 320))
        assert tokens == [14 * 14, 7 * 7]


def test_window_partition_round_trip_is_row_major():
    x = torch.arange(2 * 3 * 4 * 6, dtype=torch.float32).reshape(2, 3, 4, 6)
    windows = window_partition(x, 2)
    assert windows.shape == (2 * 2 * 3, 4, 3)
    # First window of image 0, channel 0: pixels (0,0), (0,1), (1,0), (1,1).
    assert windows[0, :, 0].tolist() == [0.0, 1.0, 6.0, 7.0]
    torch.testing.assert_close(window_reverse(windows, 2, 4, 6), x)


def test_mixer_uses_double_dt_bias():
    torch.manual_seed(0)
    mixer = MambaVision(BACKBONE_CONFIGS["small"]).levels[2].blocks[0].mixer
    with torch.no_grad():
        mixer.dt_proj.bias.uniform_(-1.0, 1.0)
    tokens = torch.randn(2, 9, 128)
    with torch.no_grad():
        out = mixer(tokens)
        # Recompute with the bias passed only once, twice over, into the scan.
        x, z = mixer.in_proj(tokens).transpose(1, 2).chunk(2, dim=1)
        x = torch.nn.functional.silu(
            torch.nn.functional.conv1d(x, mixer.conv1d_x.weight, padding="same", groups=64)
        )
        z = torch.nn.functional.silu(
            torch.nn.functional.conv1d(z, mixer.conv1d_z.weight, padding="same", groups=64)
        )
        dt, b, c = torch.split(mixer.x_proj(x.transpose(1, 2)), [8, 8, 8], dim=-1)
        delta = dt @ mixer.dt_proj.weight.T
        y = selective_scan(
            x,
            delta.transpose(1, 2),
            -torch.exp(mixer.A_log),
            b.transpose(1, 2),
            c.transpose(1, 2),
            mixer.D,
            delta_bias=2 * mixer.dt_proj.bias,
            delta_softplus=True,
        )
        expected = mixer.out_proj(torch.cat([y, z], dim=1).transpose(1, 2))
    torch.testing.assert_close(out, expected, atol=1e-5, rtol=1e-5)


def _official_like_state(cfg_name: str = "small") -> dict[str, torch.Tensor]:
    torch.manual_seed(3)
    return MambaVision(BACKBONE_CONFIGS[cfg_name], num_classes=10, feature_norm=False).state_dict()


@pytest.mark.parametrize("wrapper", ["state_dict", "model", "raw"])
def test_load_pth_tar(tmp_path, wrapper):
    state = _official_like_state()
    prefixed = {f"module.{k}": v for k, v in state.items()}
    blob = prefixed if wrapper == "raw" else {wrapper: prefixed, "epoch": 300}
    path = tmp_path / "mambavision_small.pth.tar"
    torch.save(blob, path)
    model = MambaVision(BACKBONE_CONFIGS["small"])
    left = model.load_pretrained_backbone(path)
    assert left == [f"outnorm{i}.{w}" for i in range(4) for w in ("bias", "weight")]
    own = model.state_dict()
    for key, value in state.items():
        if not key.startswith(("norm.", "head.")):
            torch.testing.assert_close(own[key], value, msg=key)


def test_load_safetensors_and_skip_mismatched_stem(tmp_path):
    from safetensors.torch import save_file

    state = _official_like_state()
    path = tmp_path / "model.safetensors"
    save_file({f"model.{k}": v.contiguous() for k, v in state.items()}, str(path))
    model = MambaVision(BACKBONE_CONFIGS["small"], in_chans=4)  # RGB-D stem cannot load
    left = model.load_pretrained_backbone(path)
    assert "patch_embed.conv_down.0.weight" in left
    torch.testing.assert_close(
        model.state_dict()["levels.3.blocks.1.mixer.qkv.weight"],
        state["levels.3.blocks.1.mixer.qkv.weight"],
    )


def test_load_errors_name_the_file(tmp_path):
    model = MambaVision(BACKBONE_CONFIGS["small"])
    missing = tmp_path / "mambavision_tiny_1k.pth.tar"
    with pytest.raises(AssetError, match="mambavision_tiny_1k.pth.tar"):
        model.load_pretrained_backbone(missing)
    torch.save({"state_dict": {"foo.weight": torch.zeros(1)}}, tmp_path / "other.pth.tar")
    with pytest.raises(AssetError, match="no MambaVision backbone keys"):
        model.load_pretrained_backbone(tmp_path / "other.pth.tar")


def test_unknown_config_lists_choices():
    with pytest.raises(UnknownNameError, match="'tiny'. Valid choices: S, T, T2, small"):
        backbone_config("tiny")
