"""Parameters of the pick motion (pregrasp → descend → close → lift → hold)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ExecutorConfig:
    control_dt: float = 0.02
    """IK / servo-command period (s); physics substeps run in between."""
    pregrasp_height: float = 0.10
    """Height of the pregrasp pose above the grasp pose (m)."""
    pregrasp_clearance: float = 0.05
    """Minimum clearance of the pregrasp TCP above the tallest object (m)."""
    lift_height: float = 0.20
    """How far the grasp is lifted (m); success needs >= 0.10."""
    hold_time: float = 1.0
    """Hold duration after the lift (s)."""
    transit_speed: float = 1.5
    """Peak joint speed for the joint-space move to the pregrasp (rad/s)."""
    cartesian_speed: float = 0.25
    """TCP speed during descent and lift (m/s)."""
    close_time: float = 0.6
    """Time to close the gripper and let the grip settle (s)."""
    settle_time: float = 0.3
    """Maximum wait for the physical arm to catch up with the command (s)."""
    position_tolerance: float = 0.005
    """Reach tolerance of the TCP (m)."""
    orientation_tolerance_deg: float = 3.0
    """Reach tolerance of the TCP orientation (deg)."""
    opening_margin: float = 0.02
    """Clearance added to the commanded opening before descending (m)."""
    ik_max_iterations: int = 300
    """Iterations for solving the pregrasp configuration from the seed."""
