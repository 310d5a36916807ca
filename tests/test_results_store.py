"""The crash-safe episode store: durable appends, torn last lines, resume, canonical order."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks.running.results_store import CorruptResultsError, ResultsStore, read_records


def make_record(env: str, policy: str, seed: int, success: bool = True) -> dict:
    return {
        "env_id": env, "object_set": "primitives", "object_split": "all", "policy": policy,
        "seed": seed, "success": success, "failure_reason": None if success else "missed",
        "timings": {"policy_s": 0.01 * seed},
    }  # fmt: skip


def test_append_is_durable_and_skips_known_keys(tmp_path: Path) -> None:
    store = ResultsStore(tmp_path)
    assert store.append(make_record("LangGrasp-Single-v0", "oracle", 3))
    assert not store.append(make_record("LangGrasp-Single-v0", "oracle", 3, success=False))
    # Readable by another process before close: the line was flushed and fsync'ed.
    lines = (tmp_path / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["success"] is True
    store.close()


def test_resume_after_torn_last_line(tmp_path: Path) -> None:
    with ResultsStore(tmp_path) as store:
        for seed in range(3):
            store.append(make_record("LangGrasp-Single-v0", "random", seed))
    path = tmp_path / "episodes.jsonl"
    full = path.read_bytes()
    # Simulate kill -9 in the middle of writing a fourth record.
    partial = json.dumps(make_record("LangGrasp-Single-v0", "random", 3)).encode()[:25]
    path.write_bytes(full + partial)

    store = ResultsStore(tmp_path)
    assert store.dropped_partial_line
    assert len(store) == 3
    assert path.read_bytes() == full  # the torn tail was cut before appending
    key = ("LangGrasp-Single-v0", "primitives", "all", "random", 3)
    assert store.missing([key]) == [key]
    store.append(make_record("LangGrasp-Single-v0", "random", 3))
    store.close()
    assert [r["seed"] for r in read_records(path)] == [0, 1, 2, 3]


def test_corrupt_middle_line_is_an_error_naming_the_line(tmp_path: Path) -> None:
    good = json.dumps(make_record("LangGrasp-Single-v0", "oracle", 0))
    (tmp_path / "episodes.jsonl").write_text(good + "\n{not json\n" + good + "\n")
    with pytest.raises(CorruptResultsError, match="line 2"):
        ResultsStore(tmp_path)


def test_finalize_gives_canonical_order_independent_of_arrival(tmp_path: Path) -> None:
    records = [
        make_record(env, policy, seed)
        for seed in range(4)
        for env in ("LangGrasp-Single-v0", "LangGrasp-Cluttered-v0")
        for policy in ("random", "oracle")
    ]
    outputs = []
    for name, order in (("forward", records), ("reverse", records[::-1])):
        out = tmp_path / name
        # Split the writes across two store sessions, as an interrupted run would.
        with ResultsStore(out) as store:
            for r in order[:5]:
                store.append(r)
        with ResultsStore(out) as store:
            for r in order:
                store.append(r)
            store.finalize()
        outputs.append((out / "episodes.jsonl").read_bytes())
    assert outputs[0] == outputs[1]
    keys = [
        (r["env_id"], r["policy"], r["seed"])
        for r in read_records(tmp_path / "forward" / "episodes.jsonl")
    ]
    assert keys == sorted(keys) and len(keys) == 16


def test_compare_runs_ignores_timings_and_reports_differences(tmp_path: Path) -> None:
    from benchmarks.compare_runs import compare

    runs = (("a", 1.0, False, False), ("b", 9.0, False, False), ("c", 1.0, True, False),
            ("d", 1.0, False, True))  # fmt: skip
    for name, slow, flip, aimed in runs:
        with ResultsStore(tmp_path / name) as store:
            for seed in range(3):
                record = make_record(
                    "LangGrasp-Single-v0", "oracle", seed, success=not (flip and seed == 1)
                )
                record["timings"] = {"policy_s": slow}
                if aimed:  # written by a version that records the aim; "a" by one before it
                    record["aimed_object"] = "cube"
                store.append(record)
    assert compare(tmp_path / "a", tmp_path / "b") == []
    assert compare(tmp_path / "a", tmp_path / "d") == []
    problems = compare(tmp_path / "a", tmp_path / "c")
    assert problems == [
        "('LangGrasp-Single-v0', 'primitives', 'all', 'oracle', 1): differs in failure_reason, success"
    ]


def test_reproducibility_check_picks_latest_of_each_stretch() -> None:
    from benchmarks.running.episode_runner import EpisodeTask
    from benchmarks.running.reproducibility_check import differing_fields, pick_tasks, summary_lines

    tasks = [
        EpisodeTask("LangGrasp-Single-v0", "primitives", "all", "oracle", s) for s in range(10)
    ]
    assert [t.seed for t in pick_tasks(tasks, 2)] == [4, 9]
    assert [t.seed for t in pick_tasks(tasks, 1)] == [9]
    assert len(pick_tasks(tasks, 50)) == 10 and pick_tasks(tasks, 0) == []
    a = make_record("LangGrasp-Single-v0", "oracle", 1)
    b = {**a, "timings": {"policy_s": 99.0}, "success": False}
    assert differing_fields(a, b) == ["success"]
    # A record from before the aim was recorded: its replay adds the field, not a difference;
    # records that both have it must match in it.
    aimed = {**a, "aimed_object": "cube"}
    assert differing_fields(a, aimed) == [] and differing_fields(aimed, a) == []
    assert differing_fields(aimed, {**aimed, "aimed_object": None}) == ["aimed_object"]
    lines = summary_lines(
        [{"episode": list(tasks[9].key), "identical": False, "differing_fields": ["success"]}]
    )
    assert lines[0].startswith("**Warning: not reproducible.** 1 of 1 episodes")


def test_a_second_writer_of_the_same_folder_is_refused_naming_the_holder(tmp_path: Path) -> None:
    import os

    from benchmarks.running.results_store import OutputInUseError

    first = ResultsStore(tmp_path)
    first.append(make_record("LangGrasp-Single-v0", "oracle", 0))
    with pytest.raises(OutputInUseError, match=rf"another run \(pid {os.getpid()} on .*--out"):
        ResultsStore(tmp_path)
    # The refused writer touched nothing; the holder goes on.
    first.append(make_record("LangGrasp-Single-v0", "oracle", 1))
    first.finalize()
    first.close()
    with ResultsStore(tmp_path) as again:  # released on close
        assert len(again) == 2


def test_the_lock_of_a_killed_run_is_released(tmp_path: Path) -> None:
    import os
    import signal
    import subprocess
    import sys

    from benchmarks.running.results_store import OutputInUseError

    root = Path(__file__).resolve().parents[1]
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom benchmarks.running.results_store import "
         f"ResultsStore\ns = ResultsStore({str(tmp_path)!r})\nprint('held', flush=True)\n"
         "time.sleep(120)"],
        cwd=root, stdout=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(root)},
    )  # fmt: skip
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        with pytest.raises(OutputInUseError, match=f"pid {holder.pid} "):
            ResultsStore(tmp_path)
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    ResultsStore(tmp_path).close()  # kill -9 freed it: the kernel drops the lock
