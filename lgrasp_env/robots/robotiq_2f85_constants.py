"""Names and measured numbers of the Menagerie Robotiq 2F-85 (``robotiq_2f85``, entry ``2f85``)."""

from __future__ import annotations

MENAGERIE_NAME = "robotiq_2f85"
ENTRY = "2f85"

BASE_BODY = "base"  # closing axis = base y, approach = base +z
TCP_SITE = "tcp"
# Midway between the finger pads (pad centres run z = 0.131 open … 0.144 closed).
TCP_POS_IN_BASE = (0.0, 0.0, 0.138)
ACTUATOR = "fingers_actuator"
CTRL_OPEN = 0.0
CTRL_CLOSED = 255.0
MAX_OPENING = 0.085  # m, between the pad surfaces when fully open
PAD_GEOMS = ("left_pad1", "left_pad2", "right_pad1", "right_pad2")
LEFT_PAD_GEOMS = ("left_pad1", "left_pad2")
RIGHT_PAD_GEOMS = ("right_pad1", "right_pad2")
LEFT_FINGER_BODIES = ("left_follower", "left_pad", "left_silicone_pad")
RIGHT_FINGER_BODIES = ("right_follower", "right_pad", "right_silicone_pad")
PAD_HALF_LENGTH = 0.01875  # pad extent along the approach axis, each side of the TCP
FINGERTIP_BELOW_TCP = 0.025  # pad tips pass the TCP by 12 mm open, 25 mm closed

# Gap between the pad surfaces (m) at steady state for a given ctrl, measured in free air
# with the menagerie model (tests/test_robot.py re-measures it).
OPENING_CALIBRATION = (
    (0.0009, 255.0),
    (0.0182, 200.0),
    (0.0364, 150.0),
    (0.0538, 100.0),
    (0.0702, 50.0),
    (0.0852, 0.0),
)


def ctrl_for_opening(opening: float) -> float:
    """Actuator command that opens the pads to ``opening`` metres (clamped to the range)."""
    import numpy as np

    gaps, ctrls = zip(*OPENING_CALIBRATION, strict=True)
    return float(np.interp(opening, gaps, ctrls))
