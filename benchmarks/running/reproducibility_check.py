"""Re-run a few finished episodes in fresh envs and compare: evidence that results are
reproducible and do not depend on which episodes ran before in the same env.

Every benchmark claim here rests on an episode being a pure function of its task (env id,
object set, split, policy, seed). A leak of state between resets (a joint target, a cached
scene, an RNG consumed in the wrong place) breaks that silently; this check catches it by
replaying episodes without any history and comparing every field but the timings.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from benchmarks.running import results_store
from benchmarks.running.episode_runner import EpisodeTask
from benchmarks.running.supervised_runner import DEFAULT_POLICY_TIMEOUT_S, SupervisedRunner

IGNORED_FIELDS = ("timings",)


def pick_tasks(tasks: Sequence[EpisodeTask], count: int) -> list[EpisodeTask]:
    """``count`` tasks spread evenly over the run, each the last of its stretch, so the
    replayed episodes are the ones with the most history before them."""
    if count <= 0 or not tasks:
        return []
    count = min(count, len(tasks))
    stride = len(tasks) / count
    return [tasks[min(len(tasks) - 1, int((i + 1) * stride) - 1)] for i in range(count)]


def differing_fields(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """Fields where record ``a`` and its replay ``b`` differ (``results_store.differing_fields``)."""
    return results_store.differing_fields(a, b, IGNORED_FIELDS)


def replay(
    tasks: Sequence[EpisodeTask],
    records: dict[tuple, dict[str, Any]],
    policy_specs: dict[str, str] | None = None,
    policy_timeout: float | None = DEFAULT_POLICY_TIMEOUT_S,
) -> list[dict[str, Any]]:
    """Run each task in a brand-new supervised worker (fresh process, env and policy, and a
    policy that hangs or crashes cannot take the run with it) and compare to its record."""
    results = []
    for task in tasks:
        runner = SupervisedRunner(policy_specs=policy_specs, policy_timeout=policy_timeout)
        try:
            fresh = runner.run(task)
        finally:
            runner.close()
        diff = differing_fields(records[task.key], fresh)
        results.append({"episode": list(task.key), "identical": not diff, "differing_fields": diff})
    return results


def summary_lines(results: Sequence[dict[str, Any]]) -> list[str]:
    """Markdown lines for ``summary.md``."""
    if not results:
        return []
    bad = [r for r in results if not r["identical"]]
    if not bad:
        return [
            f"Reproducibility check: {len(results)} of {len(results)} episodes re-run in a fresh "
            "env matched their records in every field but timings."
        ]
    lines = [
        f"**Warning: not reproducible.** {len(bad)} of {len(results)} episodes re-run in a "
        "fresh env differ from their records, so outcomes depend on episode history:"
    ]
    lines += [f"- `{tuple(r['episode'])}`: {', '.join(r['differing_fields'])}" for r in bad]
    return lines
