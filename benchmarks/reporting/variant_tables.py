"""The evaluation variants' tables: grounding (prompt swap), attempts, shake, robustness.

Each table appears only when the records hold its variant. Pairing is by episode: the same
env, objects, policy, seed, attempts and verdict.

**Grounding score** (``--prompt-swap``): a pair is a nominal episode and its swap partner
(the same scene and images, the instruction naming another object). The pair *follows the
words* when in both episodes the lifted object is the one its instruction names; since the
images are identical, only a policy that reads the words can do that (a text-blind policy,
random included, lifts the same object in both and scores 0). The score is the fraction of
pairs that follow the words among the pairs where at least one of the two episodes lifted
something: a pair where nothing was lifted at all says nothing about which object the words
sent the policy to, so it is left out and counted in the "no lift" column (the grasping
part is in the success columns). "of all pairs" counts those pairs as not following.
Intervals are Wilson 95 %.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from benchmarks.reporting.report_section import ReportSection
from benchmarks.reporting.statistics import Interval, mcnemar_exact, wilson_interval

Record = dict[str, Any]


def variant_of(record: Record) -> str:
    return str(record.get("variant", "nominal"))


def _pair_key(record: Record) -> tuple:
    return (
        record["env_id"], record.get("object_set"), record.get("object_split"),
        record["policy"], int(record["seed"]), int(record.get("max_attempts", 1)),
        record.get("verdict_mode", "standard"),
    )  # fmt: skip


def _cells(records: Sequence[Record]) -> list[tuple[str, str]]:
    """(policy, env) in first-seen order."""
    return list(dict.fromkeys((r["policy"], r["env_id"]) for r in records))


def _env(env_id: str) -> str:
    name = env_id.rpartition(":")[2].removeprefix("LangGrasp-")
    return name.rsplit("-v", 1)[0] if "-v" in name else name


def _rate(interval: Interval) -> str:
    if interval.trials == 0:
        return "—"
    return f"{interval.rate:.2f} [{interval.low:.2f}, {interval.high:.2f}]"


def _count_rate(rows: Sequence[Any], hit: Callable[[Any], bool]) -> str:
    return _rate(wilson_interval(sum(1 for r in rows if hit(r)), len(rows)))


def _pairs(records: Sequence[Record], variant: str) -> dict[tuple[str, str], list[tuple]]:
    """Per (policy, env): (nominal record, ``variant`` record) on the same episode."""
    nominal = {_pair_key(r): r for r in records if variant_of(r) == "nominal"}
    pairs: dict[tuple[str, str], list[tuple]] = {}
    for r in records:
        if variant_of(r) == variant and _pair_key(r) in nominal:
            pairs.setdefault((r["policy"], r["env_id"]), []).append((nominal[_pair_key(r)], r))
    return pairs


def _follows(record: Record) -> bool:
    return record.get("lifted_object") is not None and record["lifted_object"] == record.get(
        "target"
    )


def grounding_section(records: Sequence[Record]) -> ReportSection | None:
    pairs = _pairs(records, "prompt_swap")
    if not pairs:
        return None
    rows = []
    for (policy, env_id), all_pairs in pairs.items():
        valid = [(n, s) for n, s in all_pairs if s.get("swap_target") is not None]
        lifted = [(n, s) for n, s in valid if n.get("lifted_object") or s.get("lifted_object")]
        rows.append(
            (
                policy,
                _env(env_id),
                f"{len(valid)}"
                + (
                    f" ({len(all_pairs) - len(valid)} no swap)"
                    if len(valid) < len(all_pairs)
                    else ""
                ),
                _count_rate(valid, lambda p: bool(p[0]["success"])),
                _count_rate(valid, lambda p: bool(p[1]["success"])),
                _count_rate(valid, lambda p: bool(p[0]["success"] and p[1]["success"])),
                _count_rate(lifted, lambda p: _follows(p[0]) and _follows(p[1])),
                f"{len(lifted)} / {len(valid) - len(lifted)}",
                _count_rate(valid, lambda p: _follows(p[0]) and _follows(p[1])),
            )
        )
    return ReportSection(
        "Grounding: prompt swap (same scene, the instruction naming another object)",
        ("Policy", "Env", "Pairs", "Nominal success", "Swapped success", "Both succeed",
         "Grounding score", "Pairs with a lift / no lift", "Follows the words, of all pairs"),
        tuple(rows),
        "Grounding score: pairs in which both episodes lifted the object their instruction "
        "names, among the pairs where either episode lifted something (Wilson 95 %); a "
        "text-blind policy lifts the same object in both and scores 0. Pairs where nothing "
        "was lifted are left out of it; the last column counts them as not following. "
        "\"no swap\": scenes with no other graspable object that has an executable "
        "ground-truth grasp and can be named uniquely (no pair).",
    )  # fmt: skip


def attempts_section(records: Sequence[Record]) -> ReportSection | None:
    rows_in = [r for r in records if variant_of(r) == "nominal" and r.get("max_attempts", 1) > 1]
    if not rows_in:
        return None
    rows = []
    for policy, env_id in _cells(rows_in):
        cell = [r for r in rows_in if r["policy"] == policy and r["env_id"] == env_id]
        used = [int(r.get("attempts", 1)) for r in cell]
        k = max(int(r["max_attempts"]) for r in cell)
        rows.append(
            (
                policy, _env(env_id), str(len(cell)), str(k),
                _count_rate(cell, lambda r: bool(r.get("success_first_attempt", r["success"]))),
                _count_rate(cell, lambda r: bool(r["success"])),
                f"{sum(used) / len(used):.2f}",
            )
        )  # fmt: skip
    return ReportSection(
        "Attempts: first-attempt and within-K success",
        ("Policy", "Env", "Episodes", "K", "First attempt", "Within K", "Mean attempts used"),
        tuple(rows),
        "After a failed attempt the arm drops what it holds, returns to the observe pose and "
        "the policy gets the new observation (same episode, same instruction).",
    )


def _env_reason(record: Record) -> str | None:
    return record.get("env_failure_reason") or record.get("failure_reason")


def shake_section(records: Sequence[Record]) -> ReportSection | None:
    rows_in = [
        r for r in records if variant_of(r) == "nominal" and r.get("verdict_mode") == "shake"
    ]
    if not rows_in:
        return None
    rows = []
    for policy, env_id in _cells(rows_in):
        cell = [r for r in rows_in if r["policy"] == policy and r["env_id"] == env_id]
        lost = sum(bool(r.get("slipped_in_shake")) for r in cell)
        passed = [r for r in cell if r["success"] or r.get("slipped_in_shake")]
        rows.append(
            (
                policy, _env(env_id), str(len(cell)),
                _count_rate(cell, lambda r: bool(r["success"] or r.get("slipped_in_shake"))),
                _count_rate(cell, lambda r: bool(r["success"])),
                _count_rate(cell, lambda r: _env_reason(r) == "slipped"
                            and not r.get("slipped_in_shake")),
                _count_rate(cell, lambda r: _env_reason(r) == "slipped"),
                f"{lost} of {len(passed)}",
            )
        )  # fmt: skip
    return ReportSection(
        "Shake verdict: slip rate, standard vs shake",
        ("Policy", "Env", "Episodes", "Success (standard)", "Success (shake)",
         "Slipped (standard)", "Slipped (shake)", "Lost in the shake"),
        tuple(rows),
        "The same episodes: the standard verdict is taken after the hold, then the grasps "
        "it accepted are shaken (lateral 2 cm at 1 Hz, twist 10° at 0.6 Hz) and judged again.",
    )  # fmt: skip


def robustness_section(records: Sequence[Record]) -> ReportSection | None:
    pairs = _pairs(records, "randomized")
    if not pairs:
        return None
    rows = []
    for (policy, env_id), cell in pairs.items():
        nominal = wilson_interval(sum(bool(n["success"]) for n, _ in cell), len(cell))
        shifted = wilson_interval(sum(bool(r["success"]) for _, r in cell), len(cell))
        test = mcnemar_exact([bool(n["success"]) for n, _ in cell],
                             [bool(r["success"]) for _, r in cell])  # fmt: skip
        p = f"{test.p_value:.2g}" if test.p_value < 0.001 else f"{test.p_value:.3f}"
        same = sum(n.get("instruction") == r.get("instruction") for n, r in cell)
        rows.append(
            (
                policy, _env(env_id), str(len(cell)), _rate(nominal), _rate(shifted),
                f"{100 * (nominal.rate - shifted.rate):+.0f} pp",
                f"{test.only_a} / {test.only_b}", p, f"{same} of {len(cell)}",
            )
        )  # fmt: skip
    return ReportSection(
        "Robustness: randomised lights, table appearance and camera jitter",
        ("Policy", "Env", "Pairs", "Nominal", "Randomised", "Drop", "nominal only / "
         "randomised only", "p (exact McNemar)", "Same instruction"),
        tuple(rows),
        "The same seeds and scenes (the appearance is drawn from its own generator): drop = "
        "nominal minus randomised success. A camera jitter can change which grasps count as "
        "clear and so, rarely, the target; the last column counts the pairs that kept it.",
    )  # fmt: skip


def variant_sections(records: Sequence[Record]) -> list[ReportSection]:
    """The tables of the variants present in ``records`` (none for a plain run)."""
    builders = (grounding_section, attempts_section, shake_section, robustness_section)
    return [s for build in builders if (s := build(records)) is not None]
