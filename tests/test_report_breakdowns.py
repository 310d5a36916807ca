"""Breakdowns of success by expression type, object, category and clutter, with intervals."""

from __future__ import annotations

import csv
from pathlib import Path

from benchmarks.report import summary_markdown, summary_sections
from benchmarks.reporting.breakdown_tables import (
    breakdown_rows,
    breakdown_sections,
    expression_kind,
    write_breakdown_csv,
)
from benchmarks.reporting.section_rendering import section_html, sections_markdown
from benchmarks.reporting.statistics import wilson_interval

ENVS = ["LangGrasp-Single-v0", "LangGrasp-Cluttered-v0"]


def _objects(n: int) -> list[dict]:
    return [
        {"object_id": f"id{i}", "name": f"thing {i}", "category": "can" if i % 2 else "box"}
        for i in range(n)
    ]


def _record(policy: str, env: str, seed: int, success: bool, kind: str, noun: str,
            n: int = 4, target: str = "id0", **extra) -> dict:  # fmt: skip
    return {
        "policy": policy, "env_id": env, "seed": seed, "success": success,
        "failure_reason": None if success else "missed", "timings": {},
        "objects": _objects(n), "target": target,
        "instruction_meta": {"expression_type": kind, "noun": noun, "color": extra.pop("color", None)},
        **extra,
    }  # fmt: skip


def test_expression_kind_tells_name_synonym_colour_and_relation_apart() -> None:
    env = ENVS[1]
    assert expression_kind(_record("p", env, 0, True, "name", "thing 0")) == "name"
    assert expression_kind(_record("p", env, 0, True, "name", "tin")) == "synonym"
    assert expression_kind(_record("p", env, 0, True, "category", "box")) == "category"
    assert expression_kind(_record("p", env, 0, True, "attribute", "box", color="red")) == "colour"
    assert expression_kind(_record("p", env, 0, True, "relation", "box")) == "spatial relation"
    assert (
        expression_kind(_record("p", env, 0, True, "relation", "box", color="red"))
        == "spatial relation + colour"
    )
    assert expression_kind({"policy": "p", "env_id": env, "seed": 0, "success": False}) == "—"


def _records() -> list[dict]:
    env = ENVS[1]
    records = []
    for policy, successes in (("a", {0, 1, 2}), ("b", {3})):
        for seed in range(6):
            target = "id0" if seed % 3 else "id1"
            kind, noun = ("name", f"thing {target[-1]}") if seed < 3 else ("attribute", "box")
            records.append(
                _record(policy, env, seed, seed in successes, kind, noun, n=4 + seed % 2,
                        target=target)
            )  # fmt: skip
    # A prompt-swap episode must not count in the breakdowns.
    records.append(_record("a", env, 0, False, "name", "thing 0", variant="prompt_swap"))
    return records


def test_breakdown_counts_and_intervals_from_records(tmp_path: Path) -> None:
    rows = breakdown_rows(_records(), ["a", "b"], ENVS)
    by_key = {(r.breakdown, r.group, r.policy): r.interval for r in rows}
    assert by_key["expression", "name", "a"] == wilson_interval(3, 3)
    assert by_key["expression", "colour", "a"] == wilson_interval(0, 3)
    assert by_key["expression", "colour", "b"] == wilson_interval(1, 3)
    assert by_key["objects_in_scene", "4", "a"] == wilson_interval(2, 3)  # seeds 0, 2, 4
    assert by_key["objects_in_scene", "5", "b"] == wilson_interval(1, 3)  # seeds 1, 3, 5
    assert by_key["object", "id1", "a"] == wilson_interval(1, 2)  # seeds 0 and 3
    assert by_key["category", "can", "b"] == wilson_interval(1, 2)  # id1 is a can (seed 3)
    assert not any(r.env_id == ENVS[0] for r in rows)  # no Single episodes, no rows

    sections = breakdown_sections(_records(), ["a", "b"], ENVS)
    assert [s.header[1] for s in sections] == ["Expression", "Object", "Category", "Objects"]
    text = sections_markdown(sections)
    assert "| Cluttered | colour | 3 | 0.00 [0.00, 0.56] (0/3) | 0.33 [0.06, 0.79] (1/3) |" in text
    assert "| Cluttered | 4 | 3 |" in text and "| Cluttered | 5 | 3 |" in text

    write_breakdown_csv(tmp_path / "b.csv", _records(), ["a", "b"], ENVS)
    with (tmp_path / "b.csv").open() as f:
        table = list(csv.DictReader(f))
    row = next(
        r
        for r in table
        if (r["breakdown"], r["group"], r["policy"]) == ("expression", "colour", "b")
    )
    assert (row["successes"], row["episodes"], row["env_id"]) == ("1", "3", ENVS[1])
    assert abs(float(row["low"]) - wilson_interval(1, 3).low) < 1e-6


def test_summary_has_the_breakdowns_and_html_shows_the_same_cells() -> None:
    nominal = _records()[:-1]  # without the prompt-swap episode
    text = summary_markdown(nominal, ["a", "b"], ENVS[1:], "t")
    assert "## Success by referring-expression type (Wilson 95 % interval)" in text
    assert "## Success by number of objects in the scene (Wilson 95 % interval)" in text
    first = summary_sections(nominal, ["a", "b"], ENVS[1:])[0]
    html = section_html(first)
    assert "<strong>0.50</strong> [0.19, 0.81] (n=6)" in html  # a: 3 of 6, bold as best
    assert "| a | **0.50** [0.19, 0.81] (n=6) |" in text


def test_two_versions_of_an_env_get_their_own_columns() -> None:
    from benchmarks.report import env_column

    envs = ["LangGrasp-Cluttered-v0", "LangGrasp-Cluttered-v1", "LangGrasp-Single-v1"]
    assert [env_column(e, envs) for e in envs] == ["Cluttered-v0", "Cluttered-v1", "Single"]
    assert env_column("LangGrasp-Cluttered-v1") == "Cluttered"
    records = [
        _record("a", env, seed, success=seed < k, kind="name", noun="thing 0")
        for env, k in (("LangGrasp-Cluttered-v0", 2), ("LangGrasp-Cluttered-v1", 3))
        for seed in range(4)
    ]
    text = summary_markdown(records, ["a"], envs[:2], "t")
    assert "| Policy | Cluttered-v0 | Cluttered-v1 |" in text
    assert "| a | Cluttered-v0 | 2 |" in text and "| a | Cluttered-v1 | 1 |" in text
    assert "| Cluttered-v1 | name |" in text  # the breakdowns too
