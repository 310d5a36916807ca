"""``python -m benchmarks.report OUT``: rebuild a finished run's report from its folder.

Reads ``OUT/run.json`` (the last command's configuration, so the same policies, envs and
seeds as that run) and ``OUT/episodes.jsonl``, and writes what the run writes at its end:
``summary.md``, ``episodes.csv``, ``breakdowns.csv``, ``success.png`` and ``report.html``
(the gallery's videos already under ``OUT/report_media/`` are reused).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import tyro

from lgrasp_env.cli_errors import ConfigError, exit_on_config_error

PROG = "python -m benchmarks.report"


@dataclass(frozen=True)
class ReportConfig:
    """Rebuild summary.md, the CSVs, the chart and report.html of a benchmark run folder."""

    out: Annotated[Path, tyro.conf.Positional]
    """The run's output folder (holds run.json and episodes.jsonl)."""
    gallery: int = 1
    """Episodes per (policy, outcome) shown in report.html, re-simulated (0: none)."""
    no_gallery: bool = False
    """No episode gallery."""
    workers: int = 0
    """Processes that re-simulate the gallery's episodes (0: one per CPU core)."""
    quiet: bool = False
    """No progress bar."""


def rebuild_report(config: ReportConfig) -> str:
    """Write the report files; returns the summary.md text."""
    from benchmarks.reporting.run_report import run_notes, run_title, write_run_report
    from benchmarks.run import RunConfig, make_tasks
    from benchmarks.running.results_store import ResultsStore, record_key
    from benchmarks.running.run_plan import cpu_workers

    header_path, episodes = config.out / "run.json", config.out / "episodes.jsonl"
    for path in (header_path, episodes):
        if not path.is_file():
            raise ConfigError(f"OUT {config.out}: no {path.name} (is it a benchmarks.run folder?)")
    if config.gallery < 0:
        raise ConfigError(f"--gallery must be >= 0, 0 = no gallery (got {config.gallery})")
    if config.workers < 0:
        raise ConfigError(f"--workers must be >= 0, 0 = one per CPU core (got {config.workers})")
    header = json.loads(header_path.read_text())
    fields = {f.name for f in dataclasses.fields(RunConfig)}
    # Fields a newer or older runner did not write keep their defaults.
    saved = {k: v for k, v in (header.get("config") or {}).items() if k in fields}
    saved["policies"], saved["envs"] = tuple(saved.get("policies", ())), tuple(saved["envs"])
    run_config = RunConfig(**{**saved, "out": config.out})
    labels = list(run_config.policies)
    with ResultsStore(config.out) as store:  # takes the folder's lock: no run may be writing
        wanted = {t.key for t in make_tasks(run_config, labels)}
        records = [r for r in store.records() if record_key(r) in wanted]
        title = run_title(
            run_config.object_set, run_config.object_split, run_config.episodes, run_config.seed
        )
        return write_run_report(
            config.out, records, labels, list(run_config.envs), title, run_notes(header),
            run_config.reference, header.get("privileged_policies", ()),
            0 if config.no_gallery else config.gallery, config.quiet,
            cpu_workers(config.workers, len(records)),
        )  # fmt: skip


def main() -> None:
    config = tyro.cli(ReportConfig, prog=PROG)
    with exit_on_config_error(PROG):
        summary = rebuild_report(config)
    print(summary)
