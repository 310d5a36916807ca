"""The aimed object of a grasp (lgrasp_env.grasp_aim) and the report's aim tables."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from benchmarks.report import summary_markdown
from benchmarks.reporting.aim_tables import aim_sections
from lgrasp_env.grasp_aim import aimed_instance

SEED = 3


def test_each_objects_own_grasps_aim_at_it_and_bare_table_at_none(cluttered_env) -> None:
    env = cluttered_env.unwrapped
    cluttered_env.reset(seed=SEED)
    model, data, scene = env.scene.model, env.data, env.scene
    checked = 0
    for inst in scene.instances:
        for candidate in env.grasp_candidates(inst.instance)[:3]:
            assert aimed_instance(model, data, scene, candidate.lifted) is inst
            checked += 1
    assert checked >= 2 * 2  # at least two objects with grasps: the test tells them apart
    # The same grasp moved to a corner of the table that no object covers.
    lifted = env.grasp_candidates()[0].lifted
    pose = lifted.pose.copy()
    occupied = np.array([data.xpos[i.body_id][:2] for i in scene.instances])
    corners = [np.array([x, y]) for x in (0.25, 0.75) for y in (-0.35, 0.35)]
    free = max(corners, key=lambda c: np.min(np.linalg.norm(occupied - c, axis=1)))
    pose[:2, 3] = free
    assert aimed_instance(model, data, scene, replace(lifted, pose=pose)) is None


def test_step_info_names_the_aimed_object(cluttered_env) -> None:
    env = cluttered_env.unwrapped
    _, info = cluttered_env.reset(seed=SEED)
    others = [i for i in env.scene.instances if i.instance != info["target_instance"]]
    other = next(i for i in others if env.grasp_candidates(i.instance))
    rectangle = env.grasp_candidates(other.instance)[0].rectangle
    _, _, _, _, step = cluttered_env.step(rectangle.to_action())
    assert step["aimed_object"] == other.model.id
    assert step["aimed_instance"] == other.instance
    assert not step["success"]  # whatever it lifted, it was not the target

    _, info = cluttered_env.reset(seed=SEED)
    target_rectangle = env.grasp_candidates()[0].rectangle
    _, _, _, _, step = cluttered_env.step(target_rectangle.to_action())
    assert (step["aimed_object"], step["aimed_instance"]) == (
        info["target"],
        info["target_instance"],
    )


def _record(policy: str, seed: int, aimed: str | None, success: bool) -> dict:
    return {
        "policy": policy, "env_id": "LangGrasp-Cluttered-v0", "seed": seed, "target": "mug",
        "aimed_object": aimed, "success": success,
        "failure_reason": None if success else ("collision" if aimed == "mug" else "missed"),
    }  # fmt: skip


def test_aim_table_counts_and_pairs_aims() -> None:
    # A aims at the mug in seeds 0-7 (lifts it in 0-3), at a can in 8, at nothing in 9;
    # B aims at the mug in 0-1 only, and lifts both, then at the can.
    records = [_record("A", s, "mug", s < 4) for s in range(8)]
    records += [_record("A", 8, "can", False), _record("A", 9, None, False)]
    records += [_record("B", s, "mug" if s < 2 else "can", s < 2) for s in range(10)]
    env = "LangGrasp-Cluttered-v0"
    table, paired = aim_sections(records, ["A", "B"], [env], {env: "Cluttered"}, {env: "A"})
    assert table.rows[0] == ("A", "Cluttered", "0.80 [0.49, 0.94] (8/10)", "4/8", "1", "1")
    assert table.rows[1][2:] == ("0.20 [0.06, 0.51] (2/10)", "2/2", "8", "0")
    # A only: seeds 2-7 (6); B only: none. Exact two-sided p = 2 * 0.5**6.
    assert paired.rows == (("Cluttered", "A", "B", "6", "0", f"{2 * 0.5**6:.3f}"),)


def test_no_aim_table_for_records_without_the_field() -> None:
    records = [_record("A", s, "mug", True) for s in range(3)]
    for r in records:
        del r["aimed_object"]
    env = "LangGrasp-Cluttered-v0"
    assert aim_sections(records, ["A"], [env], {env: "Cluttered"}, {env: "A"}) == []
    assert "Aim:" not in summary_markdown(records, ["A"], [env], "old run")


@pytest.mark.parametrize("missing", ["policy", "seeds"])
def test_paired_aims_skip_what_the_reference_lacks(missing: str) -> None:
    env = "LangGrasp-Cluttered-v0"
    a = [_record("A", s, "mug", True) for s in range(3)]
    b = [_record("B", s + (10 if missing == "seeds" else 0), "mug", True) for s in range(3)]
    reference = "C" if missing == "policy" else "A"
    sections = aim_sections(a + b, ["A", "B"], [env], {env: "Cluttered"}, {env: reference})
    assert [s.title.split(":")[0] for s in sections] == ["Aim"]
