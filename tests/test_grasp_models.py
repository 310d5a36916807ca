"""Grasp models: registry, output shapes, text conditioning, the detach flag, losses fall."""

from __future__ import annotations

import pytest
import torch

from lgrasp_env.exceptions import UnknownNameError
from policies.models import MODEL_NAMES, GraspMaps, build_model
from policies.models.losses import default_loss_kind, grasp_map_loss

TEXT_DIM = 24
# The models whose output is the four maps; CLIPort, CLIP-Fusion, MaskGrasp and Det-Seg-Refine
# have their own outputs, losses and decoding (tests/test_cliport.py, test_clip_fusion.py,
# test_maskgrasp.py, test_det_seg_refine.py).
OWN_OUTPUT_MODELS = ("cliport", "clip-fusion", "maskgrasp", "det-seg-refine")
MAP_MODELS = tuple(name for name in MODEL_NAMES if name not in OWN_OUTPUT_MODELS)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _small(name: str, size: int = 64, **extra) -> torch.nn.Module:
    kwargs = {"text_dim": TEXT_DIM, **extra}
    if name in ("grconvnet", "ggcnn"):
        kwargs["image_size"] = size
    return build_model(name, **kwargs)


@pytest.mark.parametrize("name", MAP_MODELS)
def test_output_maps_at_input_resolution(name):
    torch.manual_seed(0)
    model = build_model(name, text_dim=TEXT_DIM).eval()
    with torch.no_grad():
        maps = model(torch.randn(2, 3, 224, 224), torch.randn(2, TEXT_DIM))
    assert isinstance(maps, GraspMaps)
    assert [tuple(m.shape) for m in maps] == [(2, 1, 224, 224)] * 4
    assert all(torch.isfinite(m).all() for m in maps)


@pytest.mark.parametrize("head", ["grconvnet", "bilinear", "bilinear-half", "bilinear-quarter"])
def test_graspmamba_other_sizes_depth_and_heads(head):
    model = build_model("graspmamba", text_dim=TEXT_DIM, in_channels=4, head=head).eval()
    with torch.no_grad():
        maps = model(torch.randn(1, 4, 320, 320), torch.randn(1, TEXT_DIM))
    assert [tuple(m.shape) for m in maps] == [(1, 1, 320, 320)] * 4
    with pytest.raises(
        UnknownNameError,
        match="Valid choices: bilinear, bilinear-half, bilinear-quarter, grconvnet",
    ):
        build_model("graspmamba", head="unet")


def test_half_resolution_head_has_the_bilinear_heads_parameters_and_no_full_size_conv():
    torch.manual_seed(0)
    full = build_model("graspmamba", text_dim=TEXT_DIM, fusion_dim=16, head="bilinear").eval()
    half = build_model("graspmamba", text_dim=TEXT_DIM, fusion_dim=16, head="bilinear-half")
    half.load_state_dict(full.state_dict())  # same names and shapes: one is a drop-in of the other
    half.eval()
    conv_inputs: list[tuple[int, ...]] = []
    for module in (half.head.conv1[0], half.head.conv2[0], half.head.outputs):
        module.register_forward_pre_hook(lambda _m, args: conv_inputs.append(args[0].shape[-2:]))
    image, text = torch.randn(2, 3, 128, 128), torch.randn(2, TEXT_DIM)
    with torch.no_grad():
        maps_half, maps_full = half(image, text), full(image, text)
    assert conv_inputs == [(32, 32), (64, 64), (64, 64)]
    assert [tuple(m.shape) for m in maps_half] == [(2, 1, 128, 128)] * 4
    # The same weights at lower resolution give different, but related, maps.
    assert not torch.allclose(maps_half.pos, maps_full.pos, atol=1e-4)
    quarter = build_model("graspmamba", text_dim=TEXT_DIM, fusion_dim=16, head="bilinear-quarter")
    quarter.load_state_dict(full.state_dict())
    quarter.eval()
    conv_inputs.clear()
    for module in (quarter.head.conv1[0], quarter.head.conv2[0], quarter.head.outputs):
        module.register_forward_pre_hook(lambda _m, args: conv_inputs.append(args[0].shape[-2:]))
    with torch.no_grad():
        maps_quarter = quarter(image, text)
    assert conv_inputs == [(32, 32), (32, 32), (32, 32)]
    assert [tuple(m.shape) for m in maps_quarter] == [(2, 1, 128, 128)] * 4


def test_fusion_modes():
    hier = build_model("graspmamba")
    last = build_model("graspmamba-nofusion")
    assert hier.config.fusion == "hierarchical" and last.config.fusion == "last"
    assert all(f.text is not None for f in hier.fusions)
    assert [f.text is not None for f in last.fusions] == [False, False, False, True]
    with pytest.raises(ValueError, match="fixes fusion='last'"):
        build_model("graspmamba-nofusion", fusion="hierarchical")


@pytest.mark.parametrize("kernel, size", [(3, (7, 5)), (3, (1, 2)), (5, (6, 9))])
def test_conv_of_constant_map_equals_conv_of_tiled_map(kernel, size):
    from policies.models.graspmamba import conv_of_constant_map

    g = torch.Generator().manual_seed(0)
    weight, vector = torch.randn(4, 3, kernel, kernel, generator=g), torch.randn(2, 3, generator=g)
    tiled = vector[:, :, None, None].expand(-1, -1, *size)
    expected = torch.nn.functional.conv2d(tiled, weight, padding=kernel // 2)
    torch.testing.assert_close(conv_of_constant_map(weight, vector, size), expected)


@pytest.mark.parametrize("channels", [5, 8])
def test_stage_fusion_equals_conv_of_concatenation(channels):
    # The split 3×3 conv (visual half on the map, or with the 1×1 folded in when the input has
    # fewer channels than the 6 fused ones; text half in closed form) against the paper's
    # formula computed literally: conv over Concat(Conv1×1(X), tiled text).
    from policies.models.graspmamba import StageFusion

    torch.manual_seed(0)
    fusion = StageFusion(channels, text_dim=TEXT_DIM, fusion_dim=6, with_text=True).eval()
    x, text = torch.randn(2, channels, 9, 7), torch.randn(2, TEXT_DIM)
    v = fusion.visual(x)
    tiled = fusion.text(text)[:, :, None, None].expand(-1, -1, *v.shape[-2:])
    with torch.no_grad():
        expected = fusion.fuse(torch.cat([v, tiled], dim=1))
        torch.testing.assert_close(fusion(x, text), expected, atol=1e-6, rtol=1e-5)


def test_graspmamba_scan_modes_agree():
    # 64² puts 196 and 49 tokens in the windowed stages, as at 224² with the T backbone.
    model = build_model("graspmamba", text_dim=TEXT_DIM).eval()
    image, text = torch.randn(2, 3, 64, 64), torch.randn(2, TEXT_DIM)
    outputs = {}
    with torch.no_grad():
        for mode in ("sequential", "chunked", "parallel"):
            model.backbone.set_scan_mode(mode)
            outputs[mode] = torch.cat(list(model(image, text)), dim=1)
    for mode in ("chunked", "parallel"):
        torch.testing.assert_close(outputs[mode], outputs["sequential"], atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("name", MAP_MODELS)
def test_text_changes_the_prediction(name):
    torch.manual_seed(0)
    model = _small(name).eval()
    image = torch.randn(1, 3, 64, 64)
    with torch.no_grad():
        a = model(image, torch.randn(1, TEXT_DIM))
        b = model(image, torch.randn(1, TEXT_DIM))
    assert (a.pos - b.pos).abs().max() > 1e-6


@pytest.mark.parametrize("name", ["grconvnet", "ggcnn"])
def test_faithful_flag_reproduces_the_detach(name):
    grads = {}
    for faithful in (False, True):
        torch.manual_seed(0)
        model = _small(name, faithful=faithful)
        maps = model(torch.randn(2, 3, 64, 64), torch.randn(2, TEXT_DIM))
        sum(m.square().mean() for m in maps).backward()
        grads[faithful] = model.conv1.weight.grad
    assert grads[False].abs().max() > 0
    assert grads[True] is None  # LGD's detach: the visual encoder never learns


def _target(size: int) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(1)
    pos = torch.zeros(2, 1, size, size)
    pos[:, :, 20:30, 25:40] = 1.0
    angle = torch.rand(2, 1, size, size, generator=g) * pos
    return {
        "pos": pos,
        "cos": torch.cos(2 * angle),
        "sin": torch.sin(2 * angle),
        "width": 0.4 * pos,
    }


@pytest.mark.parametrize("name", MAP_MODELS)
def test_a_few_steps_lower_the_loss(name):
    torch.manual_seed(0)
    model = _small(name)
    image, text, target = torch.randn(2, 3, 64, 64), torch.randn(2, TEXT_DIM), _target(64)
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-3)
    kind = default_loss_kind(name)
    losses = []
    for _ in range(6):
        loss = grasp_map_loss(model(image, text), target, kind)["loss"]
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    model.eval()
    with torch.no_grad():
        final = float(grasp_map_loss(model(image, text), target, kind)["loss"])
    assert final < 0.8 * losses[0], (losses, final)


def test_loss_terms():
    target = _target(8)
    zero = GraspMaps(*(torch.zeros(2, 1, 8, 8) for _ in range(4)))
    out = grasp_map_loss(zero, target, "mse")
    torch.testing.assert_close(out["pos"], target["pos"].square().mean())
    torch.testing.assert_close(out["loss"], sum(out[k] for k in ("pos", "cos", "sin", "width")))
    # Smooth-L1 is quadratic below 1: 0.5 x^2 for |x| < 1.
    sl1 = grasp_map_loss(zero, target, "smooth_l1")
    torch.testing.assert_close(sl1["width"], (0.5 * target["width"].square()).mean())
    assert default_loss_kind("ggcnn") == "mse" and default_loss_kind("graspmamba") == "smooth_l1"
    with pytest.raises(UnknownNameError, match="Valid choices: mse, smooth_l1"):
        grasp_map_loss(zero, target, "l2")  # type: ignore[arg-type]


def test_positive_weight_counts_grasp_pixels_more():
    pos = torch.zeros(1, 1, 10, 10)
    pos[..., 4:6, 4:6] = 1.0  # 4 of 100 pixels are grasps
    target = {"pos": pos, "cos": torch.ones_like(pos), "sin": 0 * pos, "width": 0.5 * pos}
    zero = GraspMaps(*(torch.zeros(1, 1, 10, 10) for _ in range(4)))
    plain = grasp_map_loss(zero, target, "mse")
    torch.testing.assert_close(grasp_map_loss(zero, target, "mse", 1.0)["loss"], plain["loss"])
    weighted = grasp_map_loss(zero, target, "mse", 25.0)
    # Weights 25 on 4 pixels, 1 on 96: the all-zero map's pos error 1 costs 100/196 per pixel.
    torch.testing.assert_close(weighted["pos"], torch.tensor(100 / 196))
    torch.testing.assert_close(weighted["cos"], torch.tensor(1.0))  # error everywhere: mean 1
    assert weighted["pos"] > 10 * plain["pos"]
    with pytest.raises(ValueError, match="positive_weight"):
        grasp_map_loss(zero, target, "mse", 0.5)


def test_registry_errors():
    with pytest.raises(UnknownNameError, match="Did you mean 'grconvnet'"):
        build_model("grconvnet3")
    with pytest.raises(TypeError, match="unknown config field.*'depthh'.*valid fields"):
        build_model("ggcnn", depthh=1)
