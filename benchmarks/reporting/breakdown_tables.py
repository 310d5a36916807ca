"""Success broken down by what the episode asked for: expression type, object, category, clutter.

Every policy faces the same seeds, so a group (say, instructions that name a colour) holds the
same episodes for every policy and the rates in one row compare like with like. Only nominal
episodes count (``variant`` missing or ``"nominal"``): prompt-swap and randomised episodes have
their own tables. Each rate carries a Wilson 95 % interval.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks.reporting.report_section import ReportSection
from benchmarks.reporting.statistics import Interval, wilson_interval

UNKNOWN = "—"  # an episode that ended before the scene existed (env_error) has no metadata


def is_nominal(record: dict[str, Any]) -> bool:
    """Older runs have no ``variant`` field; their episodes are all nominal."""
    return record.get("variant", "nominal") == "nominal"


def _target(record: dict[str, Any]) -> dict[str, Any] | None:
    for obj in record.get("objects") or ():
        if obj.get("object_id") == record.get("target"):
            return obj
    return None


def expression_kind(record: dict[str, Any]) -> str:
    """``name``, ``synonym``, ``category``, ``colour`` or ``spatial relation``.

    The env calls both a name and a synonym ``expression_type == "name"``; the record's
    target name tells them apart (a synonym is any other word for the object)."""
    meta = record.get("instruction_meta") or {}
    kind = meta.get("expression_type")
    if kind == "name":
        target = _target(record)
        return "name" if target is None or meta.get("noun") == target.get("name") else "synonym"
    if kind == "relation":
        return "spatial relation" + (" + colour" if meta.get("color") else "")
    return {"attribute": "colour", "category": "category"}.get(str(kind), UNKNOWN)


def target_object(record: dict[str, Any]) -> str:
    return str(record.get("target") or UNKNOWN)


def target_category(record: dict[str, Any]) -> str:
    target = _target(record)
    return str(target.get("category")) if target else UNKNOWN


def object_count(record: dict[str, Any]) -> str:
    objects = record.get("objects")
    return str(len(objects)) if objects else UNKNOWN


@dataclass(frozen=True)
class Breakdown:
    """One way of grouping episodes: a title and the function giving an episode's group."""

    name: str
    title: str
    group_label: str
    group_of: Callable[[dict[str, Any]], str]


BREAKDOWNS = (
    Breakdown("expression", "Success by referring-expression type", "Expression", expression_kind),
    Breakdown("object", "Success by target object", "Object", target_object),
    Breakdown("category", "Success by target category", "Category", target_category),
    Breakdown("objects_in_scene", "Success by number of objects in the scene", "Objects",
              object_count),
)  # fmt: skip


@dataclass(frozen=True)
class BreakdownRow:
    """The success of one policy on one group of one env's episodes."""

    breakdown: str
    env_id: str
    group: str
    policy: str
    interval: Interval


def _group_order(group: str) -> tuple[int, float, str]:
    # Numbers in numeric order, names alphabetically, the unknown group last.
    if group == UNKNOWN:
        return (2, 0.0, group)
    try:
        return (0, float(group), group)
    except ValueError:
        return (1, 0.0, group)


def _in_order(values: Sequence[str]) -> list[str]:
    return list(dict.fromkeys(values))


def breakdown_rows(
    records: Sequence[dict[str, Any]],
    policies: Sequence[str] | None = None,
    envs: Sequence[str] | None = None,
) -> list[BreakdownRow]:
    """Every (breakdown, env, group, policy) whose group has an episode, in table order
    (``policies`` and ``envs`` default to their order of appearance in ``records``)."""
    nominal = [r for r in records if is_nominal(r)]
    policies = list(policies) if policies is not None else _in_order([r["policy"] for r in nominal])
    envs = list(envs) if envs is not None else _in_order([r["env_id"] for r in nominal])
    rows = []
    for breakdown in BREAKDOWNS:
        groups: dict[tuple[str, str, str], list[bool]] = {}
        for r in nominal:
            key = (r["env_id"], breakdown.group_of(r), r["policy"])
            groups.setdefault(key, []).append(bool(r["success"]))
        for env_id in envs:
            names = sorted({g for (e, g, _) in groups if e == env_id}, key=_group_order)
            for group in names:
                for policy in policies:
                    outcomes = groups.get((env_id, group, policy), [])
                    rows.append(
                        BreakdownRow(breakdown.name, env_id, group, policy,
                                     wilson_interval(sum(outcomes), len(outcomes)))
                    )  # fmt: skip
    return rows


def _fmt(interval: Interval) -> str:
    if interval.trials == 0:
        return "—"
    return (
        f"{interval.rate:.2f} [{interval.low:.2f}, {interval.high:.2f}] "
        f"({interval.successes}/{interval.trials})"
    )


def breakdown_sections(
    records: Sequence[dict[str, Any]],
    policies: Sequence[str] | None = None,
    envs: Sequence[str] | None = None,
) -> list[ReportSection]:
    """One table per breakdown: a row per (env, group), a column per policy."""
    from benchmarks.report import env_column

    rows = breakdown_rows(records, policies, envs)
    policy_names = _in_order([row.policy for row in rows])
    run_envs = list(envs) if envs else _in_order([row.env_id for row in rows])
    sections = []
    for breakdown in BREAKDOWNS:
        mine = [row for row in rows if row.breakdown == breakdown.name]
        if not mine:
            continue
        cells: dict[tuple[str, str], dict[str, Interval]] = {}
        for row in mine:
            cells.setdefault((row.env_id, row.group), {})[row.policy] = row.interval
        table = []
        for (env_id, group), by_policy in cells.items():
            trials = max(iv.trials for iv in by_policy.values())
            table.append(
                (env_column(env_id, run_envs), group, str(trials),
                 *(_fmt(by_policy[p]) if p in by_policy else "—" for p in policy_names))
            )  # fmt: skip
        sections.append(
            ReportSection(
                title=f"{breakdown.title} (Wilson 95 % interval)",
                header=("Env", breakdown.group_label, "Episodes", *policy_names),
                rows=tuple(table),
                note="Nominal episodes only; each cell is rate [interval] (successes/episodes).",
            )
        )
    return sections


BREAKDOWN_CSV_FIELDS = (
    "breakdown", "env_id", "group", "policy", "successes", "episodes", "rate", "low", "high",
)  # fmt: skip


def write_breakdown_csv(
    path: Path,
    records: Sequence[dict[str, Any]],
    policies: Sequence[str] | None = None,
    envs: Sequence[str] | None = None,
) -> None:
    """``OUT/breakdowns.csv``: one row per (breakdown, env, group, policy), full precision."""
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(BREAKDOWN_CSV_FIELDS)
        for row in breakdown_rows(records, policies, envs):
            iv = row.interval
            writer.writerow(
                [row.breakdown, row.env_id, row.group, row.policy, iv.successes, iv.trials,
                 "" if iv.trials == 0 else f"{iv.rate:.6f}", f"{iv.low:.6f}", f"{iv.high:.6f}"]
            )  # fmt: skip
