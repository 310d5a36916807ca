"""The verdict of one pick: success and, when it failed, why (a fixed taxonomy)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lgrasp_env.robots import robotiq_2f85_constants as f85
from lgrasp_env.robots.kinova_gen3 import gripper_name
from lgrasp_env.scene.scene_builder import CompiledScene

FAILURE_REASONS = (
    "wrong_object",
    "missed",
    "slipped",
    "ik_unreachable",
    "collision",
    "invalid_grasp",
    "physics_error",
)
SUCCESS_LIFT = 0.10  # m the target must rise
OTHER_LIFTED = 0.05  # m another object must rise to count as lifted


@dataclass(frozen=True)
class Verdict:
    success: bool
    failure_reason: str | None
    lifted_object: str | None  # object id of what ended up in the hand
    target_rise: float
    detail: str = ""  # what a failure reason alone does not say (``slipped``: which kind)


def pad_contacts(model, data, scene: CompiledScene) -> dict[str, tuple[bool, bool]]:
    """Per instance: (touches a left pad, touches a right pad)."""
    # The whole distal finger (pad boxes and the follower link carrying them) counts: thin
    # objects are often held by the follower's inner face next to the pad.
    left_bodies = {model.body(gripper_name(b)).id for b in f85.LEFT_FINGER_BODIES}
    right_bodies = {model.body(gripper_name(b)).id for b in f85.RIGHT_FINGER_BODIES}
    left = {g for g in range(model.ngeom) if model.geom_bodyid[g] in left_bodies}
    right = {g for g in range(model.ngeom) if model.geom_bodyid[g] in right_bodies}
    body_to_instance = {inst.body_id: inst.instance for inst in scene.instances}
    touching = {inst.instance: [False, False] for inst in scene.instances}
    for i in range(data.ncon):
        c = data.contact[i]
        for pad, other in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
            instance = body_to_instance.get(int(model.geom_bodyid[other]))
            if instance is None:
                continue
            if pad in left:
                touching[instance][0] = True
            elif pad in right:
                touching[instance][1] = True
    return {k: (v[0], v[1]) for k, v in touching.items()}


def judge(
    model,
    data,
    scene: CompiledScene,
    target: str,
    start_heights: dict[str, float],
    held_after_close: bool,
) -> Verdict:
    heights = {inst.instance: float(data.xpos[inst.body_id][2]) for inst in scene.instances}
    rise = {k: heights[k] - start_heights[k] for k in heights}
    contacts = pad_contacts(model, data, scene)
    others_lifted = [k for k, r in rise.items() if k != target and r > OTHER_LIFTED]
    target_up = rise[target] >= SUCCESS_LIFT
    in_hand = all(contacts[target])
    lifted = target if target_up else (others_lifted[0] if others_lifted else None)
    lifted_id = scene.instance(lifted).model.id if lifted else None
    if target_up and in_hand and not others_lifted:
        return Verdict(True, None, lifted_id, rise[target])
    if others_lifted:
        return Verdict(False, "wrong_object", lifted_id, rise[target])
    if held_after_close or target_up:
        return Verdict(
            False, "slipped", lifted_id, rise[target], _slip_detail(rise[target], contacts[target])
        )
    return Verdict(False, "missed", lifted_id, rise[target])


def finite_state(data) -> bool:
    return bool(np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel)))


def _slip_detail(rise: float, fingers: tuple[bool, bool]) -> str:
    """Tells a target dropped from one still up but not held between both fingers (e.g.
    pressed against the palm by one finger), which ``slipped`` covers alike."""
    if rise < SUCCESS_LIFT:
        return f"held after closing, then lost: the target rose {rise:.3f} m of {SUCCESS_LIFT} m"
    touching = [side for side, on in zip(("left", "right"), fingers, strict=True) if on]
    held_by = f"the {touching[0]} finger only" if touching else "neither finger"
    return f"the target rose {rise:.3f} m but after the hold touched {held_by}"
