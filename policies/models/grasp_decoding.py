"""Decode quality/angle/width maps into ranked grasp rectangles, as GR-ConvNet does.

Smooth q (σ=2) and the angle map (σ=2) and the width map scaled by ``width_scale`` (σ=1),
take the strongest local maxima of q at least ``min_distance`` apart and above
``threshold_abs`` (skimage's ``peak_local_max`` rules, border excluded), and read angle
and width at each (or, with ``centre="region"``, at the middle of each peak's region).
GR-ConvNet multiplies the width by 150 although its targets are divided by 112 (S/2 at 224),
so rectangles come out 1.34× long; 150 is the faithful default and ``width_scale=112``
matches the targets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lgrasp_env.grasp import Grasp, wrap_angle_half_pi

# The map side GR-ConvNet's decoding constants were chosen for.
REFERENCE_SIZE = 224
CENTRES = ("peak", "region")  # DecodeConfig.centre


@dataclass(frozen=True)
class DecodeConfig:
    width_scale: float = 150.0
    """Pixels per unit of the width map (faithful 150; 112 = S/2 undoes the target scaling)."""
    q_sigma: float = 2.0
    """Gaussian σ (px) on the quality map."""
    angle_sigma: float = 2.0
    """Gaussian σ (px) on the angle map."""
    width_sigma: float = 1.0
    """Gaussian σ (px) on the width map."""
    min_distance: int = 20
    """Minimum peak separation (px), also the excluded border unless ``exclude_border`` is set."""
    threshold_abs: float = 0.2
    """Peaks must have smoothed quality strictly above this."""
    exclude_border: int | None = None
    """Border (px) where peaks are ignored; None = ``min_distance`` (skimage's default)."""
    jaw_ratio: float = 0.5
    """Rectangle height (jaw size) as a fraction of its width (opening)."""
    fallback_to_argmax: bool = False
    """Return the global quality maximum when no peak passes (a policy must always act)."""
    pixel_centre: float = 0.5
    """Added to a peak's (col, row): 0.5 for continuous coordinates where pixel c covers
    [c, c+1) (the dataset's and env's), 0 for GR-ConvNet's integer indices."""
    centre: str = "peak"
    """Where each grasp is read: ``"peak"``, the quality maximum (GR-ConvNet's); ``"region"``,
    the pixel nearest the centroid of the peak's connected region of q >= ``region_fraction``
    x the peak (the middle of the good grasps, not their best-scored edge: on a bottle lying
    down, its middle rather than one end). The best-pixel fallback is always read at the
    pixel."""
    region_fraction: float = 0.8
    """With ``centre="region"``: the share of the peak's quality that bounds its region."""

    def __post_init__(self) -> None:
        if self.centre not in CENTRES:
            raise ValueError(f"DecodeConfig.centre must be one of {CENTRES}, got {self.centre!r}")
        if not 0.0 < self.region_fraction <= 1.0:
            raise ValueError(
                f"DecodeConfig.region_fraction must be in (0, 1], got {self.region_fraction}"
            )

    @classmethod
    def for_image_size(cls, size: int, width_scale: float | None = None) -> DecodeConfig:
        """GR-ConvNet's 224-pixel settings scaled to a ``size``-pixel map, so a model trained
        at 128 neither blurs its angles over whole objects nor ignores a 20-pixel border;
        ``width_scale`` defaults to size/2, the targets' own scaling."""
        if size <= 0:
            raise ValueError(f"image size must be > 0, got {size}")
        k = size / REFERENCE_SIZE
        return cls(
            width_scale=size / 2.0 if width_scale is None else width_scale,
            q_sigma=2.0 * k,
            angle_sigma=2.0 * k,
            width_sigma=1.0 * k,
            min_distance=max(1, round(20 * k)),
        )


def _to_numpy(a: object) -> np.ndarray:
    if hasattr(a, "detach"):
        a = a.detach().cpu().numpy()  # type: ignore[union-attr]
    return np.asarray(a, dtype=np.float64).squeeze()


def smooth_maps(
    pos: npt.ArrayLike,
    cos: npt.ArrayLike,
    sin: npt.ArrayLike,
    width: npt.ArrayLike,
    config: DecodeConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(quality, angle in rad, width in px), each (H, W), smoothed like GR-ConvNet's post_process."""
    from scipy.ndimage import gaussian_filter

    q = gaussian_filter(_to_numpy(pos), config.q_sigma, mode="nearest")
    angle = np.arctan2(_to_numpy(sin), _to_numpy(cos)) / 2.0
    angle = gaussian_filter(angle, config.angle_sigma, mode="nearest")
    width_px = gaussian_filter(
        _to_numpy(width) * config.width_scale, config.width_sigma, mode="nearest"
    )
    return q, angle, width_px


def find_peaks(
    q: np.ndarray,
    min_distance: int,
    threshold_abs: float,
    num_peaks: int,
    exclude_border: int | None = None,
) -> np.ndarray:
    """(K, 2) (row, col) of the strongest local maxima, best first, pairwise Chebyshev
    distance > ``min_distance``; K <= ``num_peaks``."""
    from scipy.ndimage import maximum_filter

    border = min_distance if exclude_border is None else exclude_border
    local_max = maximum_filter(q, size=2 * min_distance + 1, mode="nearest")
    mask = (q == local_max) & (q > threshold_abs)
    if border > 0:
        mask[:border], mask[-border:], mask[:, :border], mask[:, -border:] = (
            False,
            False,
            False,
            False,
        )
    coords = np.argwhere(mask)
    order = np.argsort(-q[mask], kind="stable")
    kept: list[np.ndarray] = []
    for rc in coords[order]:
        # Plateaus yield several equal maxima; keep one per min_distance neighbourhood.
        if all(np.abs(rc - other).max() > min_distance for other in kept):
            kept.append(rc)
            if len(kept) == num_peaks:
                break
    return np.array(kept, dtype=np.int64).reshape(-1, 2)


def region_centre(q: np.ndarray, row: int, col: int, fraction: float) -> tuple[int, int]:
    """(row, col) of the pixel nearest the centroid of the connected region (4-neighbour) of
    ``q >= fraction * q[row, col]`` that holds (row, col): a pixel of the region even when
    the region is not convex."""
    from scipy.ndimage import label

    regions, _ = label(q >= fraction * q[row, col])
    rows, cols = np.nonzero(regions == regions[row, col])
    d2 = (rows - rows.mean()) ** 2 + (cols - cols.mean()) ** 2
    k = int(np.argmin(d2))  # ties: the first in row-major order
    return int(rows[k]), int(cols[k])


def decode_grasps(
    pos: npt.ArrayLike,
    cos: npt.ArrayLike,
    sin: npt.ArrayLike,
    width: npt.ArrayLike,
    num_grasps: int = 1,
    config: DecodeConfig | None = None,
) -> list[Grasp]:
    """Ranked rectangles (best first) from one image's raw maps (each (H, W) or (1, H, W)).

    Pixel coordinates are those of the maps; the list is empty when no peak passes the
    threshold, unless ``config.fallback_to_argmax``.
    """
    config = config or DecodeConfig()
    q, angle, width_px = smooth_maps(pos, cos, sin, width, config)
    peaks = find_peaks(
        q, config.min_distance, config.threshold_abs, num_grasps, config.exclude_border
    )
    # A region is the set of good grasps around a peak that passed the threshold; the
    # best-pixel fallback has none (on a flat map it would be the whole image), so it is
    # read where it is.
    centred = config.centre == "region"
    if len(peaks) == 0 and config.fallback_to_argmax:
        peaks = np.array([np.unravel_index(int(np.argmax(q)), q.shape)])
        centred = False
    grasps = []
    read: set[tuple[int, int]] = set()
    for row, col in peaks:
        if centred:
            row, col = region_centre(q, int(row), int(col), config.region_fraction)
            if (row, col) in read:  # a second peak of a region already read: one grasp
                continue
            read.add((row, col))
        w = max(float(width_px[row, col]), 1.0)  # a rectangle needs a positive opening
        grasps.append(
            Grasp(
                x=float(col) + config.pixel_centre,
                y=float(row) + config.pixel_centre,
                angle=wrap_angle_half_pi(float(angle[row, col])),
                width=w,
                height=w * config.jaw_ratio,
            )
        )
    return grasps


def decode_batch(
    maps: object, num_grasps: int = 1, config: DecodeConfig | None = None
) -> list[list[Grasp]]:
    """``decode_grasps`` for every image of a ``GraspMaps`` batch."""
    pos, cos, sin, width = (_to_numpy(m).reshape(-1, *m.shape[-2:]) for m in maps)  # type: ignore[attr-defined]
    return [
        decode_grasps(pos[i], cos[i], sin[i], width[i], num_grasps, config) for i in range(len(pos))
    ]


def decode_output(
    model: object, output: object, num_grasps: int = 1, config: DecodeConfig | None = None
) -> list[list[Grasp]]:
    """``decode_batch`` of a model's output, or the model's own ``decode_grasps`` when its
    output is not four maps (CLIPort's pick attention, CLIP-Fusion's scored proposals)."""
    own = getattr(model, "decode_grasps", None)
    if own is not None:
        return own(output, num_grasps, config or DecodeConfig())
    return decode_batch(output, num_grasps, config)


def grasp_to_rectangle(grasp: Grasp) -> tuple[float, float, float, float, float]:
    """(x, y, θ, w, h) for the rectangle metric."""
    return (grasp.x, grasp.y, grasp.angle, grasp.width, grasp.height)


__all__ = [
    "DecodeConfig",
    "decode_batch",
    "decode_grasps",
    "decode_output",
    "find_peaks",
    "grasp_to_rectangle",
    "region_centre",
]
