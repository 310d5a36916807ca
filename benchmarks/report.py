"""Turn episode records into the report: Markdown table, CSV, and a bar chart with intervals.

The Markdown table has the shape of the GraspMamba paper's robotic table (rows = policies,
columns = Single and Cluttered) with a Wilson 95 % interval in every cell, followed by the
failure reasons per cell, mean policy inference time, and an exact McNemar test of each
policy against a reference (``--reference``, default the best non-privileged policy) on
the same (paired) episodes.
"""

from __future__ import annotations

import csv
import json
import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks.reporting.aim_tables import aim_sections
from benchmarks.reporting.breakdown_tables import breakdown_sections
from benchmarks.reporting.report_section import ReportSection
from benchmarks.reporting.section_rendering import sections_markdown
from benchmarks.reporting.statistics import (
    Interval,
    format_p_value,
    mcnemar_exact,
    wilson_half_width_bound,
    wilson_interval,
)
from benchmarks.reporting.variant_tables import variant_sections

# Below this many episodes per cell the intervals are too wide to rank policies
# (SimplerEnv recommends >= 75 trials); the report says so.
UNDERPOWERED_EPISODES = 75


def env_column(env_id: str, envs: Sequence[str] = ()) -> str:
    """``LangGrasp-Cluttered-v0`` → ``Cluttered``, or ``Cluttered-v0`` when ``envs`` (the
    run's env ids) holds another version of it, so the two columns stay apart."""
    name = env_id.rpartition(":")[2].removeprefix("LangGrasp-")
    short = name.rsplit("-v", 1)[0] if "-v" in name else name
    if any(other != env_id and env_column(other) == short for other in envs):
        return name
    return short


@dataclass(frozen=True)
class Cell:
    """One (policy, env) cell of the table."""

    policy: str
    env_id: str
    interval: Interval
    reasons: dict[str, int]
    outcomes: dict[int, bool]  # seed → success, for pairing
    mean_policy_s: float


def build_cells(
    records: Sequence[dict[str, Any]], policies: Sequence[str], envs: Sequence[str]
) -> dict[tuple[str, str], Cell]:
    cells: dict[tuple[str, str], Cell] = {}
    for policy in policies:
        for env_id in envs:
            rows = [
                r
                for r in records
                if r["policy"] == policy
                and r["env_id"] == env_id
                and r.get("variant", "nominal") == "nominal"
            ]  # variants: own tables
            successes = sum(bool(r["success"]) for r in rows)
            reasons = Counter(r["failure_reason"] for r in rows if not r["success"])
            times = [r["timings"]["policy_s"] for r in rows if "policy_s" in r.get("timings", {})]
            cells[policy, env_id] = Cell(
                policy,
                env_id,
                wilson_interval(successes, len(rows)),
                {
                    str(k): v
                    for k, v in sorted(reasons.items(), key=lambda kv: (-kv[1], str(kv[0])))
                },
                {int(r["seed"]): bool(r["success"]) for r in rows},
                sum(times) / len(times) if times else math.nan,
            )
    return cells


def best_policy(cells: dict[tuple[str, str], Cell], policies: Sequence[str], env_id: str) -> str:
    """Highest success rate in the env's column; ties go to the earlier policy."""

    def rate(p: str) -> float:
        r = cells[p, env_id].interval.rate
        return -1.0 if math.isnan(r) else r

    return max(policies, key=lambda p: (rate(p), -policies.index(p)))


def reference_policy(
    cells: dict[tuple[str, str], Cell],
    policies: Sequence[str],
    env_id: str,
    reference: str | None = None,
    privileged: Sequence[str] = (),
) -> str:
    """``reference`` if given, else the best policy in the column that is not privileged
    (the oracle reads ground truth, so comparing learned policies with it says little);
    the best of all when every policy is privileged."""
    if reference is not None:
        return reference
    fair = [p for p in policies if p not in privileged]
    return best_policy(cells, fair or list(policies), env_id)


def _fmt_cell(interval: Interval, bold: bool) -> str:
    if interval.trials == 0:
        return "—"
    rate = f"**{interval.rate:.2f}**" if bold else f"{interval.rate:.2f}"
    return f"{rate} [{interval.low:.2f}, {interval.high:.2f}] (n={interval.trials})"


def summary_markdown(
    records: Sequence[dict[str, Any]],
    policies: Sequence[str],
    envs: Sequence[str],
    title: str,
    notes: Sequence[str] = (),
    reference: str | None = None,
    privileged: Sequence[str] = (),
) -> str:
    """The whole ``summary.md`` text: the title, the notes, then ``summary_sections``."""
    lines = [f"# {title}", ""]
    lines += [f"> {note}" for note in notes]
    if notes:
        lines.append("")
    sections = summary_sections(records, policies, envs, reference, privileged)
    return "\n".join(lines) + "\n" + sections_markdown(sections)


def summary_sections(
    records: Sequence[dict[str, Any]],
    policies: Sequence[str],
    envs: Sequence[str],
    reference: str | None = None,
    privileged: Sequence[str] = (),
) -> list[ReportSection]:
    """Every table of the report, in order (summary.md and report.html both render these);
    the paired tests compare every policy with ``reference_policy(..., reference, privileged)``."""
    cells = build_cells(records, policies, envs)
    best = {env_id: best_policy(cells, policies, env_id) for env_id in envs}
    refs = {e: reference_policy(cells, policies, e, reference, privileged) for e in envs}
    cols = [env_column(e, envs) for e in envs]
    success_rows = []
    for policy in policies:
        row = [_fmt_cell(cells[policy, e].interval, best[e] == policy) for e in envs]
        times = [cells[policy, e].mean_policy_s for e in envs]
        finite = [t for t in times if not math.isnan(t)]
        ms = f"{1000 * sum(finite) / len(finite):.2f}" if finite else "—"
        success_rows.append((policy, *row, ms))
    n_min = min((cells[p, e].interval.trials for p in policies for e in envs), default=0)
    warning = ""
    if 0 < n_min < UNDERPOWERED_EPISODES:
        warning = (
            f"**Warning: underpowered.** Some cells have only {n_min} episodes: a 95 % interval "
            f"can be ±{100 * wilson_half_width_bound(n_min):.0f} pp wide. Use "
            f">= {UNDERPOWERED_EPISODES} episodes per cell to rank policies."
        )
    sections = [
        ReportSection("Success rate (Wilson 95 % interval)",
                      ("Policy", *cols, "Policy time (ms)"), tuple(success_rows), warning)
    ]  # fmt: skip

    failure_rows = []
    for policy in policies:
        for env_id in envs:
            cell = cells[policy, env_id]
            failures = cell.interval.trials - cell.interval.successes
            reasons = ", ".join(f"{k} {v}" for k, v in cell.reasons.items()) or "—"
            failure_rows.append((policy, env_column(env_id, envs), str(failures), reasons))
    sections.append(
        ReportSection("Failure reasons", ("Policy", "Env", "Failures", "Reasons"),
                      tuple(failure_rows))
    )  # fmt: skip

    how = "chosen with --reference" if reference else "the best non-privileged policy per env"
    paired_rows = []
    for env_id in envs:
        top = refs[env_id]
        for policy in policies:
            if policy == top:
                continue
            a, b = cells[top, env_id].outcomes, cells[policy, env_id].outcomes
            seeds = sorted(set(a) & set(b))
            test = mcnemar_exact([a[s] for s in seeds], [b[s] for s in seeds])
            paired_rows.append(
                (env_column(env_id, envs), top, policy, str(test.only_a), str(test.only_b),
                 format_p_value(test.p_value))
            )  # fmt: skip
    sections.append(
        ReportSection(
            f"Paired comparison with the reference ({how}; exact McNemar)",
            ("Env", "Reference", "Policy", "reference only", "other only", "p"),
            tuple(paired_rows),
            "`reference only` / `other only`: episodes (same seeds) solved by one policy and "
            "not the other; p is the exact two-sided binomial test on those discordant pairs "
            "(how likely such a split would be if the two were equally good).",
        )
    )
    labels = {e: env_column(e, envs) for e in envs}
    sections += aim_sections(records, policies, envs, labels, refs)
    sections += breakdown_sections(records, policies, envs)
    sections += variant_sections(records)
    return sections


CSV_FIELDS = (
    "env_id", "object_set", "object_split", "policy", "seed", "success", "failure_reason",
    "target", "lifted_object", "instruction", "action", "policy_s", "episode_s", "error",
)  # fmt: skip
# The evaluation variants' fields (benchmarks.reporting.variant_tables); empty where absent.
VARIANT_CSV_FIELDS = (
    "variant", "verdict_mode", "max_attempts", "attempts", "success_first_attempt",
    "swap_of", "swap_target", "follows_words", "slipped_in_shake",
)  # fmt: skip


# Added after the others so that columns read by position keep their place.
AIM_CSV_FIELDS = ("aimed_object",)


def write_csv(path: Path, records: Sequence[dict[str, Any]]) -> None:
    """One row per episode; nested fields as JSON, the error as its last line."""
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS + VARIANT_CSV_FIELDS + AIM_CSV_FIELDS)
        writer.writeheader()
        for r in records:
            timings = r.get("timings") or {}
            error = r.get("error")
            writer.writerow(
                {
                    **{k: r.get(k) for k in CSV_FIELDS[:8]},
                    "instruction": r.get("instruction"),
                    "action": json.dumps(r.get("action")),
                    "policy_s": timings.get("policy_s"),
                    "episode_s": timings.get("episode_s"),
                    "error": error.strip().splitlines()[-1] if error else None,
                    **{k: r.get(k) for k in VARIANT_CSV_FIELDS},
                    "variant": r.get("variant", "nominal"),
                    "aimed_object": r.get("aimed_object"),
                }
            )


def _font(size: int) -> Any:
    from PIL import ImageFont

    try:  # Pillow >= 10.1 scales its built-in font; older ones have one small bitmap size
        return ImageFont.load_default(size=size)
    except TypeError:
        return ImageFont.load_default()


def plot_success(
    path: Path,
    records: Sequence[dict[str, Any]],
    policies: Sequence[str],
    envs: Sequence[str],
    title: str = "",
) -> None:
    """Grouped bars (one group per env, labelled under it; one bar per policy, its rate above
    the upper whisker of its Wilson 95 % interval), a legend and ``title``, as PNG."""
    from PIL import Image, ImageDraw

    cells = build_cells(records, policies, envs)
    palette = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
               (140, 86, 75), (227, 119, 194), (127, 127, 127)]  # fmt: skip
    font, small, bold = _font(15), _font(13), _font(18)
    bar_w, bar_gap, group_gap, left, right, top = 56, 8, 48, 56, 24, 78
    group_w = len(policies) * (bar_w + bar_gap) - bar_gap
    plot_w = len(envs) * group_w + (len(envs) + 1) * group_gap
    columns = max(1, min(len(policies), (left + plot_w + right) // 200))
    legend_rows = math.ceil(len(policies) / columns)
    title = (title or "LangGrasp benchmark").replace("–", "-")  # the built-in font lacks it
    subtitle = "success rate per policy and env, with its Wilson 95 % interval"
    measure = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    text_w = max(measure.textlength(title, font=bold), measure.textlength(subtitle, font=small))
    width = int(max(left + plot_w + right, left + text_w + right))
    plot_h = 300
    height = top + plot_h + 40 + 22 * legend_rows + 10
    image = Image.new("RGB", (width, height), "white")
    draw = ImageDraw.Draw(image)

    def y_of(v: float) -> float:
        return top + (1 - v) * plot_h

    draw.text((left, 8), title, fill="black", font=bold)
    draw.text((left, 34), subtitle, fill=(80, 80, 80), font=small)
    for tick in range(0, 11, 2):
        y = y_of(tick / 10)
        draw.line([(left, y), (width - right, y)], fill=(225, 225, 225))
        draw.text((left - 34, y - 8), f"{tick / 10:.1f}", fill="black", font=small)
    x = left + group_gap + (width - left - right - plot_w) // 2
    for env_id in envs:
        group_start = x
        for i, policy in enumerate(policies):
            iv = cells[policy, env_id].interval
            if iv.trials:
                draw.rectangle([x, y_of(iv.rate), x + bar_w, y_of(0)], fill=palette[i % 8])
                cx = x + bar_w / 2
                draw.line([(cx, y_of(iv.low)), (cx, y_of(iv.high))], fill="black", width=2)
                for v in (iv.low, iv.high):
                    draw.line([(cx - 8, y_of(v)), (cx + 8, y_of(v))], fill="black", width=2)
                label = f"{iv.rate:.2f}"
                label_w = draw.textlength(label, font=small)
                draw.text((cx - label_w / 2, y_of(iv.high) - 18), label, fill="black", font=small)
            x += bar_w + bar_gap
        trials = max(cells[p, env_id].interval.trials for p in policies)
        name = f"{env_column(env_id, envs)} (n={trials})"
        name_w = draw.textlength(name, font=font)
        draw.text((group_start + (group_w - name_w) / 2, y_of(0) + 8), name, fill="black",
                  font=font)  # fmt: skip
        x = group_start + group_w + group_gap
    draw.line([(left, y_of(0)), (width - right, y_of(0))], fill="black")
    draw.line([(left, top), (left, y_of(0))], fill="black")
    column_w = (width - left - right) // columns
    for i, policy in enumerate(policies):  # legend under the axis
        lx, ly = left + column_w * (i % columns), y_of(0) + 40 + 22 * (i // columns)
        draw.rectangle([lx, ly + 3, lx + 12, ly + 15], fill=palette[i % len(palette)])
        draw.text((lx + 18, ly), policy[:28], fill="black", font=font)
    image.save(path)


if __name__ == "__main__":  # python -m benchmarks.report OUT
    from benchmarks.reporting.report_cli import main

    main()
