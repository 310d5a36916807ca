"""What the env reports: ``info`` at reset and after a step, and the privileged scene summary
used by dataset generation. Functions of the env, kept apart so the env class stays short."""

from __future__ import annotations

from typing import Any

import numpy as np

from lgrasp_env.envs import episode_builder as episodes
from lgrasp_env.scene.object_placement import matrix_to_quat


def object_records(env) -> list[dict[str, Any]]:
    return [
        {
            "instance": inst.instance,
            "object_id": inst.model.id,
            "name": inst.model.name,
            "category": inst.model.category,
            "colors": list(inst.model.colors),
            "graspable": inst.model.graspable,
            "segmentation_id": inst.body_id,
            "position": [float(v) for v in env.data.xpos[inst.body_id]],
        }
        for inst in env.scene.instances
    ]


def reset_info(env) -> dict[str, Any]:
    target = env.scene.instance(env.target_instance)
    expression = env.instruction.expression
    return {
        "objects": object_records(env),
        "target": target.model.id,
        "target_instance": target.instance,
        "target_name": target.model.name,
        "instruction": env.instruction.text,
        "instruction_meta": {
            "template": env.instruction.template,
            "expression_type": expression.type,
            "expression": expression.text,
            "noun": expression.noun,
            "color": expression.color,
            "relation": expression.relation,
        },
        "object_set": env.object_set.name,
        "object_split": env.object_split,
        "randomization": env.randomization_draw,
        "timings": (
            {
                "reset": env._reset_seconds,
                "render": env._timings.get("render", 0.0),
                # Process CPU seconds of the observation's render and of the accepted
                # layout's settling physics (rejected layouts' physics is in neither).
                "render_cpu": env._timings.get("render_cpu", 0.0),
                "physics_cpu": env._timings.get("reset_physics_cpu", 0.0),
            }
            if env.report_timings
            else {}
        ),
        "physics_steps": int(env._timings["reset_physics_steps"]),
    }


def step_info(
    env, verdict, lifted, parsed, execution, invalid, seconds, aimed=None
) -> dict[str, Any]:
    """``aimed``: the ``ObjectInstance`` the action was aimed at (``grasp_aim``), or None."""
    # Third-person frames grabbed during the motion (rgb_array_list only).
    timings = {"step": seconds, "render": getattr(env, "_step_render_seconds", 0.0)}
    warnings: dict[str, int] = {}
    phases: dict[str, float] = {}
    detail = invalid or ""
    if execution is not None:
        timings.update(
            ik=execution.ik_seconds,
            physics=execution.physics_seconds,
            physics_cpu=execution.physics_cpu_seconds,
        )
        timings["physics_steps"] = execution.physics_steps
        warnings, phases = execution.warnings, execution.phase_times
        detail = execution.detail or detail
    detail = detail or verdict.detail
    timings["total"] = seconds + env._reset_seconds
    target = env.scene.instance(env.target_instance)
    position = lifted.pose[:3, 3]

    return {
        "success": bool(verdict.success),
        "failure_reason": verdict.failure_reason,
        "failure_detail": detail,
        "target": target.model.id,
        "target_instance": target.instance,
        "target_name": target.model.name,
        "lifted_object": verdict.lifted_object,
        "aimed_object": None if aimed is None else aimed.model.id,
        "aimed_instance": None if aimed is None else aimed.instance,
        "target_rise": verdict.target_rise,
        "executed_pose": {
            "position": [float(v) for v in position],
            "quaternion": [float(v) for v in matrix_to_quat(lifted.pose[:3, :3])],
            "opening": float(lifted.opening),
        },
        "action": [float(v) for v in parsed.to_action()],
        "attempt": env.attempts,
        "verdict_mode": env.verdict,
        **({"slipped_in_shake": env.slipped_in_shake} if env.verdict == "shake" else {}),
        "phase_times": phases,
        "physics_steps": int(timings.pop("physics_steps", 0)),
        "timings": timings if env.report_timings else {},
        "warnings": warnings,
    }


def describe_scene(env) -> list[dict[str, Any]]:
    """Per graspable object: a unique instruction and all its gt rectangles (pixels)."""
    from lgrasp_env.language.instruction_templates import make_instruction
    from lgrasp_env.language.referring_expression import choose_expression

    infos = episodes.scene_object_infos(env.data, env.scene)
    # Own stream, fixed at reset: describing a scene must not change what comes after it.
    rng = np.random.default_rng(env.describe_seed)
    records = []
    for inst in env.scene.instances:
        rectangles = [c.rectangle for c in env.candidates.get(inst.instance, [])]
        if not rectangles:
            continue
        if inst.instance == env.target_instance:
            instruction = env.instruction
        else:
            info = next(i for i in infos if i.instance == inst.instance)
            expression = choose_expression(info, infos, rng)
            if expression is None:
                continue
            instruction = make_instruction(expression, inst.instance, rng)
        records.append(
            {
                "instance": inst.instance,
                "object_id": inst.model.id,
                "name": inst.model.name,
                "instruction": instruction.text,
                "rectangles": rectangles,
            }
        )
    return records
