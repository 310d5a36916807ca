"""Names and poses of the Menagerie Kinova Gen3 (``kinova_gen3``, entry ``gen3``)."""

from __future__ import annotations

MENAGERIE_NAME = "kinova_gen3"
ENTRY = "gen3"
FLANGE_SITE = "pinch_site"  # the tool flange; the gripper is attached here
GRIPPER_PREFIX = "gripper/"
ARM_JOINTS = tuple(f"joint_{i}" for i in range(1, 8))
ARM_ACTUATORS = ARM_JOINTS
BASE_BODY = "base_link"
# The convex hulls of these links overlap at every joint-1 angle and would lock joint 1.
EXCLUDED_CONTACT_PAIRS = (("base_link", "shoulder_link"),)
# Joint speed limit for the executor (rad/s); the Gen3 spec allows about 1.4 (large) / 2.4 (small).
JOINT_VELOCITY_LIMIT = 1.2

# Gripper pointing down 0.45 m above (0.25, 0), behind the overhead camera's view and close
# (in joint space) to the poses above the workspace.
OBSERVE_QPOS = (0.475, -0.139, 2.77, -1.491, -0.052, -1.781, 1.666)
# Menagerie's "home": the arm reaching forward, the gripper pointing down.
HOME_QPOS = (0.0, 0.26179939, 3.14159265, -2.26892803, 0.0, 0.95993109, 1.57079633)
