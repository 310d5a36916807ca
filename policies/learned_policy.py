"""LearnedGraspPolicy: a trained grasp network behind the policy protocol.

The observation's RGB(-D) image is padded (edge-replicated) to a square, so the scale is
uniform and angles survive, resized to the network's input, normalised like the training
data (RGB /255 minus its mean; depth minus its mean, clipped to ±1, as the last channel),
and the decoded rectangles are mapped back to the observation's pixels.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from lgrasp_env.exceptions import AssetError
from lgrasp_env.grasp import Grasp

# Opening (m) for the best guess when no grasp passes the threshold: wide enough for most
# household objects' narrow side (<= 73 mm is graspable), inside the 2F-85's 85 mm.
FALLBACK_OPENING = 0.07
# Where a policy reads each grasp (DecodeConfig.centre). "region" since 2026-12-22: a peak's
# region covers every good grasp of the object, and its middle is the one that holds (the
# peak often sits at an end of a lying bottle, which slips, or off a can's axis, which lands
# a pad on the rim). The rectangle metric still decodes at the peak, as GR-ConvNet does.
DEFAULT_CENTRE = "region"


class LearnedGraspPolicy:
    """``act(obs)`` -> best rectangle ``[x, y, angle, width, height]`` (float32) in obs pixels."""

    def __init__(
        self,
        model: Any,
        text_encoder: Any,
        model_name: str,
        image_size: int = 224,
        use_depth: bool = False,
        decode: dict[str, Any] | None = None,
        device: str = "cpu",
        threads: int | None = 1,
        centre: str = DEFAULT_CENTRE,
    ):
        """``threads``: CPU threads for inference, fixed so that an action is bit-identical in
        every process whatever its own setting (torch's CPU kernels sum in a thread-dependent
        order, so 1 and 2 threads differ in the last bits); None uses the process's setting.
        ``centre``: where grasps are read (``DecodeConfig.centre``: ``"region"`` or
        ``"peak"``, the decoding of the runs before 2026-12-22)."""
        from policies.models.grasp_decoding import DecodeConfig

        self.model = model.to(device).eval()
        self.text_encoder = text_encoder
        self.name = model_name
        self.image_size = image_size
        self.use_depth = use_depth
        # A policy must always act: when no peak passes the threshold, the best pixel is
        # executed at FALLBACK_OPENING (its own width map there is usually a sliver), and
        # ``last_decision`` says so, so the runner can report the episode as low-confidence.
        self.decode = DecodeConfig(
            **{**(decode or {}), "fallback_to_argmax": False, "centre": centre}
        )
        self.fallback = DecodeConfig(
            **{**(decode or {}), "fallback_to_argmax": True, "centre": centre}
        )
        self.device = device
        self.threads = threads
        self.last_decision: dict[str, Any] = {}

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path,
        device: str = "cpu",
        text_encoder: Any = None,
        threads: int | None = 1,
        sha256: str | None = None,
        centre: str = DEFAULT_CENTRE,
    ) -> LearnedGraspPolicy:
        """Load a checkpoint written by ``policies.train``; ``text_encoder`` overrides the
        encoder named in it (e.g. to share one instance between policies); ``threads`` and
        ``centre`` as in the constructor; ``sha256``: the file must have this hash (a
        committed checkpoint's card). Loaded with ``weights_only=True``; a broken file raises ``AssetError`` naming
        it."""
        from policies.checkpoint_file import read_checkpoint
        from policies.models import build_model
        from policies.text_encoders import build_text_encoder

        path = Path(path)
        ckpt = read_checkpoint(path, sha256)
        for key in ("model", "config", "state_dict", "text_encoder"):
            if key not in ckpt:
                raise AssetError(f"{path} is not a policies.train checkpoint: no {key!r} entry")
        model = build_model(ckpt["model"], **ckpt["config"])
        model.load_state_dict(ckpt["state_dict"])
        if text_encoder is None:
            text_encoder = build_text_encoder(
                ckpt["text_encoder"], ckpt.get("text_encoder_path"), device
            )
        return cls(
            model,
            text_encoder,
            ckpt["model"],
            ckpt.get("image_size", 224),
            ckpt.get("use_depth", False),
            ckpt.get("decode"),
            device,
            threads,
            centre,
        )

    def reset(self, env: Any) -> None:
        """Learned policies see only observations."""

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        return self.act_batch([obs])[0]

    def act_topk(self, obs: dict[str, Any], k: int) -> list[np.ndarray]:
        """Up to ``k`` rectangles, best first (at least one)."""
        return [g.to_action() for g in self.predict([obs], k)[0]]

    def act_batch(self, observations: list[dict[str, Any]]) -> list[np.ndarray]:
        return [grasps[0].to_action() for grasps in self.predict(observations, 1)]

    def predict(self, observations: list[dict[str, Any]], k: int = 1) -> list[list[Grasp]]:
        """Ranked ``Grasp``s in each observation's pixel coordinates."""
        import torch

        if not observations:
            return []
        # Everything numeric inside: preprocessing, encoder, network and decoding all run torch
        # kernels whose results depend on the thread count.
        with torch.no_grad(), _cpu_threads(self.threads):
            images, transforms = zip(*(self._preprocess(o) for o in observations), strict=True)
            text = self.text_encoder.encode([str(obs["instruction"]) for obs in observations])
            decoded, confident = self._ranked_grasps(torch.stack(images), text, observations, k)
        out = []
        for grasps, sure, obs, transform in zip(
            decoded, confident, observations, transforms, strict=True
        ):
            mapped = to_image_frame(grasps, transform)
            if not sure:
                mapped[0] = _at_least_opening(mapped[0], obs, FALLBACK_OPENING, self.decode)
            out.append(mapped)
        # For act(): what the last (single) prediction rests on.
        self.last_decision = {"confident": confident[-1], "fallback_opening": FALLBACK_OPENING}
        return out

    def _ranked_grasps(
        self, images: Any, text: Any, observations: list[dict[str, Any]], k: int
    ) -> tuple[list[list[Grasp]], list[bool]]:
        """Up to ``k`` grasps per image in network pixels, and whether each image had one above
        the threshold (if not, its list holds the single best-pixel fallback)."""
        from policies.models.grasp_decoding import decode_output

        maps = self.model(images.to(self.device), text.to(self.device))
        decoded = decode_output(self.model, maps, k, self.decode)
        confident = [bool(grasps) for grasps in decoded]
        if not all(confident):
            fallbacks = decode_output(self.model, maps, 1, self.fallback)
            decoded = [g or f for g, f in zip(decoded, fallbacks, strict=True)]
        return decoded, confident

    def _preprocess(self, obs: dict[str, Any]) -> tuple[Any, tuple[float, float, float]]:
        """(C, S, S) network input and (scale, pad_x, pad_y) with x_net = (x_obs + pad_x) * scale."""
        import torch
        import torch.nn.functional as F

        rgb = np.asarray(obs["rgb"])
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"obs['rgb'] must be H x W x 3, got shape {rgb.shape}")
        h, w = rgb.shape[:2]
        side = max(h, w)
        pad_y, pad_x = (side - h) // 2, (side - w) // 2
        pads = ((pad_y, side - h - pad_y), (pad_x, side - w - pad_x))
        channels = [np.pad(rgb.astype(np.float32) / 255.0, (*pads, (0, 0)), mode="edge")]
        if self.use_depth:
            if "depth" not in obs:
                raise ValueError("this model was trained with depth, but obs has no 'depth'")
            depth = np.asarray(obs["depth"], dtype=np.float32).reshape(h, w)
            channels.append(np.pad(depth, pads, mode="edge")[..., None])
        x = torch.from_numpy(np.concatenate(channels, axis=2)).permute(2, 0, 1)[None]
        size = self.image_size
        if side != size:
            # Pixel c covers [c, c+1) at both resolutions, so coordinates scale by size/side.
            x = F.interpolate(
                x, size=(size, size), mode="bilinear", align_corners=False, antialias=True
            )
        x = x[0]
        x[:3] -= x[:3].mean()
        if self.use_depth:
            x[3] = (x[3] - x[3].mean()).clamp(-1.0, 1.0)
        return x.contiguous(), (size / side, float(pad_x), float(pad_y))


def to_image_frame(grasps: Any, transform: tuple[float, float, float]) -> list[Grasp]:
    """Grasps from the network's letterboxed input back to observation pixels."""
    scale, pad_x, pad_y = transform
    return [
        Grasp(g.x / scale - pad_x, g.y / scale - pad_y, g.angle, g.width / scale, g.height / scale)
        for g in grasps
    ]


def _at_least_opening(grasp: Grasp, obs: dict[str, Any], opening: float, decode: Any) -> Grasp:
    """``grasp`` widened to span ``opening`` metres at its centre's depth (pinhole: pixels =
    metres * fx / depth); unchanged when already wider or when the depth is unusable."""
    from dataclasses import replace

    depth = np.asarray(obs.get("depth", np.zeros((0, 0))), dtype=np.float64)
    fx = float(np.asarray(obs.get("intrinsics", np.eye(3)))[0, 0])
    h, w = depth.shape[:2] if depth.ndim == 2 else (0, 0)
    row, col = int(np.clip(grasp.y, 0, max(h - 1, 0))), int(np.clip(grasp.x, 0, max(w - 1, 0)))
    z = float(depth[row, col]) if h and w else 0.0
    if not (np.isfinite(z) and z > 0 and np.isfinite(fx) and fx > 0):
        return grasp
    width = max(grasp.width, opening * fx / z)
    return replace(grasp, width=width, height=width * decode.jaw_ratio)


@contextmanager
def _cpu_threads(count: int | None) -> Iterator[None]:
    """torch's intra-op thread count set to ``count`` inside the block (None: unchanged)."""
    import torch

    previous = torch.get_num_threads()
    if count is None or count == previous:
        yield
        return
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(previous)
