"""A misbehaving policy costs one recorded episode: hangs, SystemExit and os._exit are
contained, serially and with two workers, and the other policies' records are untouched."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks.run import RunConfig, run
from benchmarks.running.results_store import read_records

ENVS = ("LangGrasp-Single-v0",)
TIMEOUT_S = 4.0

MISBEHAVING = """
import os
import time

class Sleeping:
    def reset(self, env):
        pass
    def act(self, obs):
        time.sleep(600)

class Exiting:
    def reset(self, env):
        pass
    def act(self, obs):
        raise SystemExit(3)

class Vanishing:
    def reset(self, env):
        pass
    def act(self, obs):
        os._exit(7)
"""


@pytest.fixture(scope="module")
def specs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    path = tmp_path_factory.mktemp("plugins") / "misbehaving.py"
    path.write_text(MISBEHAVING)
    return {name: f"{path}:{name}" for name in ("Sleeping", "Exiting", "Vanishing")}


@pytest.mark.parametrize("workers", [1, 2])
def test_bad_policies_cost_one_episode_each(specs: dict[str, str], tmp_path: Path, workers: int):
    out = tmp_path / f"workers{workers}"
    policies = ("oracle", specs["Sleeping"], specs["Exiting"], specs["Vanishing"])
    # Serially, the replay check re-runs the sleeping and vanishing episodes too (1, 3, 5, 7).
    verify = 4 if workers == 1 else 0
    run(RunConfig(policies=policies, envs=ENVS, episodes=2, seed=3, out=out, workers=workers,
                  verify=verify, quiet=True, policy_timeout=TIMEOUT_S, gallery=0))  # fmt: skip
    records = list(read_records(out / "episodes.jsonl"))
    assert len(records) == 4 * 2  # nothing lost, nothing in flight dropped
    by_policy: dict[str, list[dict]] = {}
    for record in records:
        by_policy.setdefault(record["policy"], []).append(record)
    assert all(r["success"] for r in by_policy["oracle"])
    sleeping = by_policy[specs["Sleeping"]]
    assert [r["failure_reason"] for r in sleeping] == ["policy_timeout"] * 2
    assert f"within {TIMEOUT_S:g} s" in sleeping[0]["error"]
    assert all(TIMEOUT_S <= r["timings"]["episode_s"] < TIMEOUT_S + 60 for r in sleeping)
    assert sleeping[0]["instruction"] and sleeping[0]["objects"]  # the scene it failed on
    exiting = by_policy[specs["Exiting"]]
    assert [r["failure_reason"] for r in exiting] == ["policy_crash"] * 2
    assert "SystemExit: 3" in exiting[0]["error"]
    vanishing = by_policy[specs["Vanishing"]]
    assert [r["failure_reason"] for r in vanishing] == ["policy_crash"] * 2
    assert "exit code 7" in vanishing[0]["error"]
    summary = (out / "summary.md").read_text()
    assert "policy_timeout 2" in summary and "policy_crash 2" in summary
    # Resume does not retry them: they are that policy's results.
    header = json.loads((out / "run.json").read_text())
    assert header["episodes_run"] == 8
    replayed = header["reproducibility"]
    assert len(replayed) == verify and all(r["identical"] for r in replayed), replayed
    run(RunConfig(policies=policies, envs=ENVS, episodes=2, seed=3, out=out, workers=workers,
                  verify=0, quiet=True, policy_timeout=TIMEOUT_S, gallery=0))  # fmt: skip
    assert json.loads((out / "run.json").read_text())["episodes_run"] == 0
