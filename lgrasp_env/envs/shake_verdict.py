"""The shake verdict (``verdict="shake"``): after the hold, shake what the gripper holds.

A grasp the standard verdict accepts is shaken through the arm, then judged again: first
laterally (the TCP moves horizontally across the jaws' closing axis, the direction only
friction resists; ``SHAKE_LATERAL_*``), then rotationally (the TCP twists about its vertical
approach axis; ``SHAKE_TWIST_*``), then it holds still for ``SHAKE_SETTLE_S``. Each motion is ``amplitude * sin(2 pi f t) * sin^2(pi t / T)`` over
``T = cycles / f``: smooth at both ends, its peak (exactly the amplitude, at ``T / 2``) in
the middle. A target that is no longer up and in both fingers afterwards is ``slipped``.
5.3 s of simulated time; measured on primitives Cluttered seeds 0-7, 7 of 8 oracle grasps
survive it (larger amplitudes, e.g. 4 cm at 1.5 Hz or a 15 deg tilt, dropped half of them).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from lgrasp_env.envs.grasp_verdict import Verdict, finite_state, judge
from lgrasp_env.robots import robotiq_2f85_constants as f85

VERDICTS = ("standard", "shake")
SHAKE_LATERAL_M = 0.02  # peak horizontal TCP displacement, across the closing axis
SHAKE_LATERAL_HZ = 1.0  # peak acceleration about 0.1 g, peak speed 0.13 m/s
SHAKE_LATERAL_CYCLES = 2.5
SHAKE_TWIST_DEG = 10.0  # peak rotation about the approach (vertical) axis
SHAKE_TWIST_HZ = 0.6  # peak angular speed 0.66 rad/s, under the 1.2 rad/s joint limit
SHAKE_TWIST_CYCLES = 1.5
SHAKE_SETTLE_S = 0.3  # still at the hold pose before the second judgement


def shake_profile(t: float, frequency: float, cycles: float) -> float:
    """The unit shake at time ``t`` (s): 0 at both ends, peak 1 at the middle."""
    duration = cycles / frequency
    return math.sin(2 * math.pi * frequency * t) * math.sin(math.pi * t / duration) ** 2


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    x, y, z = axis / np.linalg.norm(axis)
    c, s = math.cos(angle), math.sin(angle)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def shake_targets(hold: np.ndarray, control_dt: float) -> Iterator[np.ndarray]:
    """TCP targets (4×4 world), one per control step: lateral, twist, then still."""
    closing = hold[:3, 1]  # TCP y is the jaws' closing axis
    across = np.cross(closing, [0.0, 0.0, 1.0])
    across = across / np.linalg.norm(across) if np.linalg.norm(across) > 1e-6 else hold[:3, 0]
    steps = round(SHAKE_LATERAL_CYCLES / SHAKE_LATERAL_HZ / control_dt)
    for k in range(1, steps + 1):
        target = hold.copy()
        offset = SHAKE_LATERAL_M * shake_profile(k * control_dt, SHAKE_LATERAL_HZ,
                                                 SHAKE_LATERAL_CYCLES)  # fmt: skip
        target[:3, 3] += offset * across
        yield target
    steps = round(SHAKE_TWIST_CYCLES / SHAKE_TWIST_HZ / control_dt)
    for k in range(1, steps + 1):
        target = hold.copy()
        angle = math.radians(SHAKE_TWIST_DEG) * shake_profile(
            k * control_dt, SHAKE_TWIST_HZ, SHAKE_TWIST_CYCLES
        )
        target[:3, :3] = _rotation(np.array([0.0, 0.0, 1.0]), angle) @ hold[:3, :3]
        yield target
    for _ in range(max(1, round(SHAKE_SETTLE_S / control_dt))):
        yield hold


def shake_and_judge(
    executor, model, data, scene, target: str, start_heights: dict[str, float]
) -> tuple[Verdict, bool]:
    """Shake a grasp the standard verdict accepted and judge it again; returns the verdict
    and whether the shake lost the target (then the verdict is ``slipped``)."""
    hold = executor.commanded_tcp_pose()
    moved = executor.follow(
        shake_targets(hold, executor.config.control_dt), f85.CTRL_CLOSED, "shake"
    )
    if not moved or not finite_state(data):
        return Verdict(False, "physics_error", None, 0.0), False
    after = judge(model, data, scene, target, start_heights, held_after_close=True)
    if after.success:
        return after, False
    lost = "held through the hold, lost in the shake" + (
        f"; {after.detail}" if after.detail else ""
    )
    return Verdict(False, "slipped", after.lifted_object, after.target_rise, lost), True
