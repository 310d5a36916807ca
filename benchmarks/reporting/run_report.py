"""Everything a run writes about its results, from its records and its ``run.json`` header.

``benchmarks.run`` calls ``write_run_report`` at the end of a run; ``python -m
benchmarks.report OUT`` calls it for a finished folder, with the title and notes rebuilt from
``OUT/run.json``, so both write the same ``summary.md``, ``episodes.csv``, ``breakdowns.csv``,
``success.png`` and ``report.html``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

REPORT_FILE = "report.html"


def run_title(object_set: str, object_split: str, episodes: int, seed: int) -> str:
    return (
        f"LangGrasp benchmark: {object_set}/{object_split} objects, "
        f"{episodes} episodes per cell, seeds {seed}–{seed + episodes - 1}"
    )


def manifest_digest(header: dict[str, Any]) -> str:
    manifests = header.get("object_manifest") or {}
    digests = [m.get("sha256", "?")[:12] for m in manifests.values()]
    return ", ".join(digests) or "?"


def run_notes(header: dict[str, Any]) -> list[str]:
    """The lines under the title: provenance, cost and the reproducibility check."""
    from benchmarks.running.reproducibility_check import summary_lines

    config, git = header.get("config") or {}, header.get("git") or {}
    commit = (git.get("commit") or "unknown")[:10]
    return [
        f"git {commit}{' (dirty)' if git.get('dirty') else ''}, "
        f"objects sha256 {manifest_digest(header)}, {config.get('workers')} worker(s) "
        f"({config.get('backend')}), wall time {float(header.get('wall_s') or 0):.0f} s for "
        f"{header.get('episodes_run', 0)} new episodes",
        *policy_files_lines(header),
        *summary_lines(header.get("reproducibility") or []),
    ]


def policy_files_lines(header: dict[str, Any]) -> list[str]:
    """One line naming the file and sha256 behind each policy of the run that has one, so two
    summaries of ``graspmamba`` say whether they are the same checkpoint."""
    files = header.get("policy_files") or {}
    labels = [
        label for label in (header.get("config") or {}).get("policies") or [] if label in files
    ]
    if not labels:
        return []
    named = [
        f"{label} = {Path(files[label]['file']).name} {files[label]['sha256'][:12]}"
        for label in labels
    ]
    return ["policy files (sha256): " + ", ".join(named)]


def write_run_report(
    out: Path,
    records: Sequence[dict[str, Any]],
    policies: Sequence[str],
    envs: Sequence[str],
    title: str,
    notes: Sequence[str] = (),
    reference: str | None = None,
    privileged: Sequence[str] = (),
    gallery: int = 1,
    quiet: bool = False,
    workers: int = 1,
) -> str:
    """Write the report files into ``out``; returns the summary.md text. ``gallery``: episodes
    per (policy, outcome) to re-simulate for report.html (0: no gallery), in ``workers``
    processes."""
    from benchmarks.report import plot_success, summary_markdown, summary_sections, write_csv
    from benchmarks.reporting.breakdown_tables import write_breakdown_csv
    from benchmarks.reporting.html_report import write_html_report
    from benchmarks.reporting.report_gallery import render_gallery

    summary = summary_markdown(records, policies, envs, title, notes, reference, privileged)
    (out / "summary.md").write_text(summary)
    write_csv(out / "episodes.csv", records)
    write_breakdown_csv(out / "breakdowns.csv", records, policies, envs)
    plot_success(out / "success.png", records, policies, envs, title)
    items = (
        render_gallery(out, records, gallery, policies, envs, quiet, workers) if gallery > 0 else []
    )
    sections = summary_sections(records, policies, envs, reference, privileged)
    write_html_report(out / REPORT_FILE, title, notes, sections, out / "success.png", items)
    if not quiet:
        print(f"report: {out / REPORT_FILE} ({len(items)} gallery episodes)", file=sys.stderr)
    return summary
