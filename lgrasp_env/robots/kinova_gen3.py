"""Kinova Gen3 with a Robotiq 2F-85 attached at the flange, as one ``mujoco.MjSpec``."""

from __future__ import annotations

from typing import TYPE_CHECKING

from lgrasp_env.exceptions import AssetError
from lgrasp_env.paths import ensure_menagerie_root
from lgrasp_env.robots import kinova_gen3_constants as gen3
from lgrasp_env.robots import robotiq_2f85_constants as f85

if TYPE_CHECKING:
    import mujoco


def load_menagerie_spec(name: str, entry: str) -> mujoco.MjSpec:
    """Parse a Menagerie entry point through the ``mujoco_menagerie`` package."""
    ensure_menagerie_root()
    import mujoco_menagerie

    try:
        return mujoco_menagerie.get(name).spec(entry)
    except mujoco_menagerie.MenagerieError as error:
        raise AssetError(
            f"could not load Menagerie model {name!r} (entry {entry!r}): {error}. "
            "Set MENAGERIE_ROOT to a Menagerie checkout, or unset it to download."
        ) from error


def load_gripper_spec() -> mujoco.MjSpec:
    """The Robotiq 2F-85 with a ``tcp`` site midway between its finger pads."""
    import mujoco

    spec = load_menagerie_spec(f85.MENAGERIE_NAME, f85.ENTRY)
    base = spec.body(f85.BASE_BODY)
    base.add_site(
        name=f85.TCP_SITE,
        pos=list(f85.TCP_POS_IN_BASE),
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[0.004, 0, 0],
        group=5,
        rgba=[1, 0, 0, 1],
    )
    return spec


def build_robot_spec() -> mujoco.MjSpec:
    """Gen3 + 2F-85 with gravity compensation, its base at the world origin.

    Gripper names carry the ``gripper/`` prefix (``gripper/tcp``, ``gripper/left_pad1``).
    """
    spec = load_menagerie_spec(gen3.MENAGERIE_NAME, gen3.ENTRY)
    # The 2F-85 model is tuned for elliptic cones and a high impratio; keep them.
    spec.option.impratio = 10.0
    spec.option.cone = 1  # mjCONE_ELLIPTIC
    for key in list(spec.keys):
        spec.delete(key)
    gripper = load_gripper_spec()
    spec.attach(gripper, site=spec.site(gen3.FLANGE_SITE), prefix=gen3.GRIPPER_PREFIX)
    for body1, body2 in gen3.EXCLUDED_CONTACT_PAIRS:
        spec.add_exclude(bodyname1=body1, bodyname2=body2)
    # Gravity compensation, as the Gen3's own controller provides: without it the position
    # servos sag ~7 mm at the TCP.
    for body in spec.bodies:
        if body.name and body.name != "world":
            body.gravcomp = 1.0
    return spec


def tcp_site_name() -> str:
    return gen3.GRIPPER_PREFIX + f85.TCP_SITE


def gripper_name(name: str) -> str:
    """Full name of a gripper element in the combined model."""
    return gen3.GRIPPER_PREFIX + name
