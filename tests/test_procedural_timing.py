"""benchmarks.procedural_timing: pools timed in their own processes, taking turns."""

from __future__ import annotations

import pytest

from benchmarks.env_checks.pool_episodes import PoolEpisodes
from benchmarks.procedural_timing import interleave_order, interleaved, measure, ratio_table


def test_the_order_reverses_every_seed_so_each_run_sits_at_each_end_equally():
    assert interleave_order(3, 0) == [0, 1, 2]
    assert interleave_order(3, 1) == [2, 1, 0]
    positions = {run: [] for run in range(4)}
    for seed in range(6):
        for position, run in enumerate(interleave_order(4, seed)):
            positions[run].append(position)
    # Every run's mean position is the middle: a linear drift costs each run the same.
    assert {sum(p) / len(p) for p in positions.values()} == {1.5}


def _result(pool: int, per_episode: bool | None, reset: float, step: float) -> dict:
    return {
        "pool": pool,
        "compile_per_episode": per_episode,
        "E": {"reset_s": reset, "step_s": step},
    }


def test_ratio_table_divides_by_the_smallest_per_episode_pool_and_by_the_shared_model():
    results = [
        _result(20, False, 0.1, 0.5),
        _result(20, None, 0.2, 0.5),
        _result(1000, None, 0.3, 0.6),
    ]
    rows = ratio_table(results, ("E",)).splitlines()[2:]
    assert rows == [
        "| 1000 | 20 pool, per episode | 1.50 / 1.20 / 1.29 |",
        "| 20 | 20 pool, shared model | 2.00 / 1.00 / 1.17 |",
        "| 1000 | 20 pool, shared model | 3.00 / 1.20 / 1.50 |",
    ]


def test_interleaved_runs_every_pool_in_its_own_process_and_reports_each():
    runs = [(2, False), (2, None), (3, None)]
    results = interleaved(runs, 2, ("LangGrasp-Single-v1",))
    assert [(r["pool"], r["compile_per_episode"]) for r in results] == runs
    for result in results:
        timings = result["LangGrasp-Single-v1"]
        assert timings["reset_s"] > 0 and timings["step_s"] > 0
        assert timings["step_steps"] > 0
        assert result["env_rss_mb"] > 0 and result["max_rss_mb"] >= result["env_rss_mb"] - 1
    # Only the per-episode paths compile at reset.
    assert "compile_cpu_s" not in results[0]["LangGrasp-Single-v1"]
    assert results[1]["LangGrasp-Single-v1"]["compile_cpu_s"] > 0
    # The same seeds over the same two objects: the 2-pool's scenes are the same on both paths.
    assert (
        results[0]["LangGrasp-Single-v1"]["step_steps"]
        == results[1]["LangGrasp-Single-v1"]["step_steps"]
    )
    # The same episodes as one pool timed alone in this process (``--no-interleave``).
    alone = measure(3, 2, None, ("LangGrasp-Single-v1",))["LangGrasp-Single-v1"]
    for key in ("reset_steps", "step_steps"):
        assert alone[key] == results[2]["LangGrasp-Single-v1"][key]


def test_pool_episodes_refuse_an_episode_outside_prepare_and_finish():
    timing = PoolEpisodes(2, None, 1)
    with pytest.raises(RuntimeError, match="prepare"):
        timing.episode(0)


def test_a_failing_pool_process_is_reported_with_its_pool_not_hung():
    with pytest.raises(RuntimeError, match=r"(?s)pool 2 \(per_episode=None\) failed.*NoSuchEnv"):
        interleaved([(2, None)], 1, ("LangGrasp-NoSuchEnv-v0",))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--pools", "20", "0"], "--pools: every pool size must be >= 1"),
        (["--pools", "-5"], "--pools: every pool size must be >= 1"),
        (["--episodes", "0"], "--episodes must be >= 1"),
    ],
)
def test_a_bad_count_is_refused_in_one_line_before_any_process_starts(argv, message):
    import subprocess
    import sys

    run = subprocess.run(
        [sys.executable, "-m", "benchmarks.procedural_timing", *argv],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2
    assert message in run.stderr
    assert "Traceback" not in run.stderr
