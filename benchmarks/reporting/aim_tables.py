"""Grounding apart from grasping: was each grasp aimed at the named object?

The env records in ``info["aimed_object"]`` the object that lay between the jaws when the
action arrived (``lgrasp_env.grasp_aim``), so a failure splits into a grounding error (aimed
at another object, or at none) and a grasping error (aimed at the target, not lifted).
Success alone mixes the two: a model that finds the right object more often but grasps it
worse can tie with one that grasps well and picks wrong. Only nominal episodes count, and
only records that have the field (runs made before it was recorded have no such table).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from benchmarks.reporting.breakdown_tables import is_nominal
from benchmarks.reporting.report_section import ReportSection
from benchmarks.reporting.statistics import format_p_value, mcnemar_exact, wilson_interval

AIM_FIELD = "aimed_object"


def _aim_records(
    records: Sequence[dict[str, Any]], policy: str, env_id: str
) -> list[dict[str, Any]]:
    return [
        r
        for r in records
        if r.get("policy") == policy
        and r.get("env_id") == env_id
        and AIM_FIELD in r
        and is_nominal(r)
    ]


def on_target(record: dict[str, Any]) -> bool:
    aimed = record.get(AIM_FIELD)
    return aimed is not None and aimed == record.get("target")


def aim_sections(
    records: Sequence[dict[str, Any]],
    policies: Sequence[str],
    envs: Sequence[str],
    env_labels: Mapping[str, str],
    references: Mapping[str, str],
) -> list[ReportSection]:
    """The aim table, and the paired comparison of aims with each env's reference policy;
    none when no record has the field. ``env_labels``: the column name of each env."""
    if not any(AIM_FIELD in r for r in records):
        return []
    rows = []
    for policy in policies:
        for env_id in envs:
            cell = _aim_records(records, policy, env_id)
            if not cell:
                continue
            aimed = [r for r in cell if on_target(r)]
            interval = wilson_interval(len(aimed), len(cell))
            lifted = sum(bool(r.get("success")) for r in aimed)
            other = sum(r.get(AIM_FIELD) is not None and not on_target(r) for r in cell)
            nothing = sum(r.get(AIM_FIELD) is None for r in cell)
            rows.append(
                (
                    policy,
                    env_labels.get(env_id, env_id),
                    f"{interval.rate:.2f} [{interval.low:.2f}, {interval.high:.2f}] "
                    f"({len(aimed)}/{len(cell)})",
                    f"{lifted}/{len(aimed)}" if aimed else "—",
                    str(other),
                    str(nothing),
                )
            )
    if not rows:
        return []
    sections = [
        ReportSection(
            "Aim: was the grasp on the named object? (Wilson 95 % interval)",
            ("Policy", "Env", "aimed at the target", "lifted it", "at another object",
             "at no object"),
            tuple(rows),
            "The object between the jaws when the action arrived, before anything moved "
            "(rays cast down over the central half of the span between the pads). Failures "
            "aimed at the target are grasping errors; the others are grounding errors, "
            "whether or not the other object came up.",
        )
    ]  # fmt: skip
    paired = []
    for env_id in envs:
        reference = references.get(env_id)
        ref_cell = {r["seed"]: on_target(r) for r in _aim_records(records, reference, env_id)}
        if not ref_cell:
            continue
        for policy in policies:
            if policy == reference:
                continue
            cell = {r["seed"]: on_target(r) for r in _aim_records(records, policy, env_id)}
            seeds = sorted(set(ref_cell) & set(cell))
            if not seeds:
                continue
            test = mcnemar_exact([ref_cell[s] for s in seeds], [cell[s] for s in seeds])
            paired.append(
                (env_labels.get(env_id, env_id), reference, policy, str(test.only_a),
                 str(test.only_b), format_p_value(test.p_value))
            )  # fmt: skip
    if paired:
        sections.append(
            ReportSection(
                "Paired aim comparison with the reference (exact McNemar)",
                ("Env", "Reference", "Policy", "reference only", "other only", "p"),
                tuple(paired),
                "Episodes (same seeds) where one policy aimed at the target and the other did "
                "not, whatever either grasp did then.",
            )
        )
    return sections
