"""Grasp representations: the planar image rectangle (the env's action) and a 6-DoF pose.

Rectangle convention (GR-ConvNet / Grasp-Anything): centre ``(x, y)`` in pixels with x to
the right and y down, ``angle`` in radians of the gripper's closing axis against the image's
horizontal axis, positive anticlockwise *as seen in the image* (so the closing axis points
along ``(cos a, -sin a)`` in ``(x, y)``), ``width`` = opening along the closing axis and
``height`` = jaw size across it, both in pixels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lgrasp_env.exceptions import InvalidActionError

RECTANGLE_FIELDS = ("x", "y", "angle", "width", "height")
POSE_FIELDS = ("x", "y", "z", "qw", "qx", "qy", "qz", "opening")
# Narrower than this the rectangle has no closing direction left (its two ends coincide in
# floating point and the lifted pose would be NaN).
MIN_WIDTH_PX = 0.01
# Actions are float32 boxes: a value beyond float32 is not a number the space can hold.
FLOAT32_MAX = float(np.finfo(np.float32).max)


def _as_numbers(action: object, fields: tuple[str, ...], kind: str) -> np.ndarray:
    """``action`` as a flat float64 array of ``len(fields)`` numbers, else InvalidActionError."""
    described = f"a {kind} action is {len(fields)} numbers [{', '.join(fields)}]"
    if isinstance(action, str | bytes | dict):
        raise InvalidActionError(f"{described}, got a {type(action).__name__}: {action!r:.80}")
    try:
        a = np.asarray(action, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as error:
        raise InvalidActionError(f"{described}, got {action!r:.80} ({error})") from None
    if a.shape != (len(fields),):
        raise InvalidActionError(
            f"a {kind} action has {len(fields)} fields {fields}, got shape {np.shape(action)}"
        )
    for name, value in zip(fields, a, strict=True):
        if not math.isfinite(value):
            raise InvalidActionError(f"grasp field {name!r} is not finite: {value}")
        if abs(value) > FLOAT32_MAX:
            raise InvalidActionError(
                f"grasp field {name!r} = {value:g} is beyond float32 (|value| <= {FLOAT32_MAX:g})"
            )
    return a


def wrap_angle_half_pi(angle: float) -> float:
    """Map an angle to [-pi/2, pi/2): a parallel-jaw grasp is symmetric under pi."""
    return (angle + math.pi / 2) % math.pi - math.pi / 2


@dataclass(frozen=True)
class Grasp:
    """A planar grasp rectangle in image pixels; ``to_action()`` gives the env's ``Box(5)``."""

    x: float
    y: float
    angle: float
    width: float
    height: float

    @classmethod
    def from_action(cls, action: npt.ArrayLike) -> Grasp:
        a = _as_numbers(action, RECTANGLE_FIELDS, "rectangle")
        return cls(*(float(v) for v in a))

    def to_action(self) -> np.ndarray:
        return np.array([self.x, self.y, self.angle, self.width, self.height], dtype=np.float32)

    def validate(self, image_width: int, image_height: int) -> None:
        """Raise InvalidActionError naming the first bad field; nothing is executed then."""
        for field in RECTANGLE_FIELDS:
            value = getattr(self, field)
            if not math.isfinite(value):
                raise InvalidActionError(f"grasp field {field!r} is not finite: {value}")
        if self.width <= 0:
            raise InvalidActionError(f"grasp field 'width' (opening) must be > 0, got {self.width}")
        if self.width < MIN_WIDTH_PX:
            raise InvalidActionError(
                f"grasp field 'width' (opening) must be >= {MIN_WIDTH_PX} px, got {self.width:g}"
            )
        if self.height <= 0:
            raise InvalidActionError(
                f"grasp field 'height' (jaw size) must be > 0, got {self.height}"
            )
        if not 0 <= self.x < image_width:
            raise InvalidActionError(
                f"grasp field 'x' = {self.x} is outside the image (0 <= x < {image_width})"
            )
        if not 0 <= self.y < image_height:
            raise InvalidActionError(
                f"grasp field 'y' = {self.y} is outside the image (0 <= y < {image_height})"
            )

    @property
    def closing_axis_px(self) -> np.ndarray:
        """Unit closing direction in (x, y) pixel coordinates."""
        return np.array([math.cos(self.angle), -math.sin(self.angle)])

    def corners(self) -> np.ndarray:
        """(4, 2) corners as (x, y), in order around the rectangle."""
        u = self.closing_axis_px * self.width / 2
        v = np.array([math.sin(self.angle), math.cos(self.angle)]) * self.height / 2
        c = np.array([self.x, self.y])
        return np.stack([c - u - v, c + u - v, c + u + v, c - u + v])

    def to_grasp_anything_row(self, quality: float = 1.0) -> list[float]:
        """``[q, x, y, w, h, θ°]`` with Grasp-Anything's sign (θ° = -degrees(angle))."""
        return [quality, self.x, self.y, self.width, self.height, -math.degrees(self.angle)]

    @classmethod
    def from_grasp_anything_row(cls, row: npt.ArrayLike) -> Grasp:
        _, x, y, w, h, theta_deg = (float(v) for v in np.asarray(row).reshape(-1)[:6])
        return cls(x, y, -math.radians(theta_deg), w, h)


@dataclass(frozen=True)
class GraspPose:
    """A 6-DoF world-frame grasp: TCP position (m), TCP orientation (wxyz), opening (m).

    The TCP frame's z axis is the approach direction (pointing from the palm towards the
    fingertips, so ``-z_world`` for a top-down grasp) and its y axis is the closing axis.
    As an action it is ``Box(8)``: ``[x, y, z, qw, qx, qy, qz, opening]``.
    """

    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    opening: float

    @classmethod
    def from_action(cls, action: npt.ArrayLike) -> GraspPose:
        a = _as_numbers(action, POSE_FIELDS, "pose")
        # Scaled before squaring: components ~1e155 would overflow the norm to inf (q -> NaN).
        scale = float(np.max(np.abs(a[3:7])))
        norm = scale * float(np.linalg.norm(a[3:7] / scale)) if scale > 0 else 0.0
        if norm < 1e-6:
            raise InvalidActionError(
                f"grasp field 'quaternion' has (near) zero norm {norm:g}; it must be >= 1e-06"
            )
        if a[7] <= 0:
            raise InvalidActionError(f"grasp field 'opening' must be > 0, got {a[7]}")
        q = (a[3:7] / scale) / (norm / scale)
        return cls(tuple(a[:3]), tuple(q), float(a[7]))  # type: ignore[arg-type]

    def to_action(self) -> np.ndarray:
        return np.array([*self.position, *self.quaternion, self.opening], dtype=np.float32)
