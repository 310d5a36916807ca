"""End-to-end benchmark runs on the real envs: resume after kill -9, plug-ins, policy errors,
serial vs process pool vs Ray identity, and a policy behind the ZeroMQ server."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from benchmarks.run import RunConfig, run
from benchmarks.running.policy_loading import load_policy
from benchmarks.running.results_store import read_records
from lgrasp_env.exceptions import AssetError, UnknownNameError

ROOT = Path(__file__).resolve().parent.parent
# Small on purpose: every test here runs real MuJoCo episodes on a shared 2-core machine.
ENVS = ("LangGrasp-Single-v0",)
GOOD_POLICIES = ("oracle", "random", "examples/my_policy.py:MyPolicy")
EPISODES = 2
SEED = 7

BAD_POLICIES = """
import numpy as np

class Raising:
    name = "raising"
    def reset(self, env):
        pass
    def act(self, obs):
        raise RuntimeError("deliberate failure for " + obs["instruction"])

class NaNGrasp:
    name = "nan"
    def reset(self, env):
        pass
    def act(self, obs):
        return np.array([np.nan, 10.0, 0.0, 20.0, 10.0], dtype=np.float32)
"""


def _env_ready() -> bool:
    try:
        import gymnasium as gym

        import lgrasp_env  # noqa: F401

        return ENVS[0] in gym.registry
    except Exception:  # noqa: BLE001
        return False


needs_env = pytest.mark.skipif(not _env_ready(), reason="LangGrasp envs are not registered")


def _subprocess_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    env.setdefault("MUJOCO_GL", "egl")
    return env


def _cli_args(out: Path, policies: tuple[str, ...]) -> list[str]:
    return [
        "--policies", *policies, "--envs", *ENVS, "--episodes", str(EPISODES),
        "--seed", str(SEED), "--out", str(out), "--quiet", "--verify", "0", "--workers", "1",
        "--no-gallery",
    ]  # fmt: skip


def _outcomes(path: Path) -> list[dict]:
    """Records without the fields that measure time rather than outcome."""
    records = []
    for record in read_records(path):
        record.pop("timings", None)
        records.append(record)
    return records


@pytest.fixture(scope="module")
def policies_under_test(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, ...]:
    """The real policies plus two broken ones from a separate file (they cost no physics)."""
    policy_file = tmp_path_factory.mktemp("plugins") / "bad_policies.py"
    policy_file.write_text(BAD_POLICIES)
    return (*GOOD_POLICIES, f"{policy_file}:Raising", f"{policy_file}:NaNGrasp")


@pytest.fixture(scope="module")
def reference(
    tmp_path_factory: pytest.TempPathFactory, policies_under_test: tuple[str, ...]
) -> Path:
    """An uninterrupted serial run in this process."""
    out = tmp_path_factory.mktemp("reference")
    run(RunConfig(policies=policies_under_test, envs=ENVS, episodes=EPISODES, seed=SEED, out=out,
                  workers=1, verify=1, quiet=True, gallery=0))  # fmt: skip
    return out


def test_unknown_policy_lists_valid_names() -> None:
    with pytest.raises(UnknownNameError, match="Valid choices: .*oracle.*random"):
        load_policy("oracel")
    with pytest.raises(UnknownNameError, match="Did you mean 'oracle'"):
        load_policy("oracel")


def test_learned_policy_without_checkpoint_names_file_and_command(monkeypatch, tmp_path) -> None:
    import policies

    monkeypatch.setattr(policies, "CHECKPOINT_DIR", tmp_path)  # as before any training
    with pytest.raises(AssetError, match=r"ggcnn\.pt.*python -m policies\.train --model ggcnn"):
        load_policy("ggcnn")


def raising_or_nan(by_policy: dict, policies_under_test: tuple) -> list[dict]:
    """The broken policies' records: no grasp was executed, so there is no aim."""
    return by_policy[policies_under_test[3]] + by_policy[policies_under_test[4]]


@needs_env
def test_reference_run_records_and_report(reference: Path, policies_under_test: tuple) -> None:
    records = list(read_records(reference / "episodes.jsonl"))
    assert len(records) == len(ENVS) * len(policies_under_test) * EPISODES
    assert len({(r["env_id"], r["policy"], r["seed"]) for r in records}) == len(records)
    assert {r["seed"] for r in records} == set(range(SEED, SEED + EPISODES))
    for r in records:
        assert isinstance(r["success"], bool)
        assert r["success"] == (r["failure_reason"] is None)
        assert r["instruction"] and r["objects"] and r["target"]
        assert isinstance(r.get("failure_detail", ""), str)
    # Paired design: every policy saw the same instruction and scene for the same seed.
    by_episode: dict = {}
    for r in records:
        by_episode.setdefault((r["env_id"], r["seed"]), set()).add(
            (r["instruction"], json.dumps(r["objects"], sort_keys=True))
        )
    assert all(len(v) == 1 for v in by_episode.values())
    by_policy = {p: [r for r in records if r["policy"] == p] for p in policies_under_test}
    assert all(r["success"] for r in by_policy["oracle"])
    # Every executed grasp records what it was aimed at; the oracle's is the target.
    assert all(r["aimed_object"] == r["target"] for r in by_policy["oracle"])
    assert all("aimed_object" not in r for r in raising_or_nan(by_policy, policies_under_test))
    assert all(len(r["action"]) == 5 and r["timings"]["policy_s"] >= 0 for r in by_policy["random"])

    raising, nan = by_policy[policies_under_test[3]], by_policy[policies_under_test[4]]
    assert all(r["failure_reason"] == "policy_error" for r in raising)
    assert "RuntimeError: deliberate failure for " in raising[0]["error"]
    assert "Traceback" in raising[0]["error"]
    assert all(r["failure_reason"] == "invalid_grasp" for r in nan)
    assert "'x'" in nan[0]["error"]

    summary = (reference / "summary.md").read_text()
    assert "| Policy | Single | Policy time (ms) |" in summary
    assert f"| oracle | **1.00** [0.34, 1.00] (n={EPISODES}) |" in summary
    assert f"policy_error {EPISODES}" in summary and f"invalid_grasp {EPISODES}" in summary
    header = json.loads((reference / "run.json").read_text())
    assert len(header["object_manifest"]["primitives/all"]["sha256"]) == 64
    assert header["versions"]["mujoco"] and "commit" in header["git"]
    assert header["config"]["policies"] == list(policies_under_test)
    # The last episode, re-run in a fresh env, reproduced its record.
    assert [r["identical"] for r in header["reproducibility"]] == [True]
    assert "Reproducibility check: 1 of 1 episodes" in summary
    assert (
        f"| oracle | Single | 1.00 [0.34, 1.00] ({EPISODES}/{EPISODES}) | {EPISODES}/{EPISODES} |"
        in summary
    )
    csv_lines = (reference / "episodes.csv").read_text().splitlines()
    assert len(csv_lines) == len(records) + 1
    assert (reference / "success.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "<h2>Success by target object" in (reference / "report.html").read_text()
    assert (reference / "breakdowns.csv").read_text().startswith("breakdown,env_id,group,")


@needs_env
def test_kill_9_then_rerun_equals_uninterrupted_run(
    reference: Path, policies_under_test: tuple, tmp_path: Path
) -> None:
    out = tmp_path / "interrupted"
    command = [sys.executable, "-m", "benchmarks.run", *_cli_args(out, policies_under_test)]
    total = len(ENVS) * len(policies_under_test) * EPISODES
    process = subprocess.Popen(command, cwd=ROOT, env=_subprocess_env(),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    episodes = out / "episodes.jsonl"
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and process.poll() is None:
        if episodes.exists() and episodes.read_bytes().count(b"\n") >= 2:
            break
        time.sleep(0.02)
    assert process.poll() is None, "the run finished before it could be interrupted"
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    done = episodes.read_bytes().count(b"\n")
    assert 2 <= done < total

    result = subprocess.run(command, cwd=ROOT, env=_subprocess_env(), capture_output=True,
                            text=True, timeout=300)  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    assert f"{done} of {total} episodes already done" in result.stderr
    assert _outcomes(episodes) == _outcomes(reference / "episodes.jsonl")
    # run.json keeps both invocations: the killed one never finished.
    history = json.loads((out / "run.json").read_text())["history"]
    assert [h["finished_utc"] is None for h in history] == [True, False]
    assert [h["episodes_done_at_start"] for h in history] == [0, done]
    assert history[1]["command"][2:] == command[3:]  # [python, .../run.py, *args]


@needs_env
def test_two_workers_match_serial(
    reference: Path, policies_under_test: tuple, tmp_path: Path
) -> None:
    out = tmp_path / "workers2"
    run(RunConfig(policies=policies_under_test, envs=ENVS, episodes=EPISODES, seed=SEED, out=out,
                  workers=2, verify=0, quiet=True, gallery=0))  # fmt: skip
    assert _outcomes(out / "episodes.jsonl") == _outcomes(reference / "episodes.jsonl")


@needs_env
@pytest.mark.slow
def test_ray_matches_serial(reference: Path, policies_under_test: tuple, tmp_path: Path) -> None:
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    run(RunConfig(policies=policies_under_test, envs=ENVS, episodes=EPISODES, seed=SEED, out=out,
                  workers=2, backend="ray", verify=0, quiet=True, gallery=0))  # fmt: skip
    assert _outcomes(out / "episodes.jsonl") == _outcomes(reference / "episodes.jsonl")


@needs_env
@pytest.mark.parametrize("spec", ["examples/my_policy.py:MyPolicy", "random"])
def test_policy_server_matches_in_process(reference: Path, tmp_path: Path, spec: str) -> None:
    # "random" draws its stream from the episode seed, which is all that crosses the wire.
    pytest.importorskip("zmq")
    server = subprocess.Popen(
        [sys.executable, "-m", "benchmarks.policy_server", "--policy", spec,
         "--address", "tcp://127.0.0.1:0"],
        cwd=ROOT, env=_subprocess_env(), stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        line = server.stdout.readline()  # "serving SPEC on tcp://127.0.0.1:PORT"
        address = line.strip().rsplit(" ", 1)[-1]
        assert address.startswith("tcp://127.0.0.1:"), line
        out = run(RunConfig(policies=(address,), envs=ENVS, episodes=EPISODES, seed=SEED,
                            out=tmp_path / "remote", workers=1, verify=0, quiet=True,
                            gallery=0))  # fmt: skip
    finally:
        server.send_signal(signal.SIGINT)
        try:
            server.wait(timeout=60)  # generous: CI machines can be busy
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
    remote = _outcomes(out / "episodes.jsonl")
    local = [r for r in _outcomes(reference / "episodes.jsonl") if r["policy"] == spec]
    assert len(remote) == len(local) == len(ENVS) * EPISODES
    for r in remote:
        assert r.pop("policy") == address
    for r in local:
        r.pop("policy")
    assert remote == local


def test_entry_point_and_module_specs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # A minimal installed distribution: importlib.metadata finds its entry points on sys.path.
    (tmp_path / "plugin_policies.py").write_text(
        "class Fixed:\n    name = 'fixed'\n    def reset(self, env):\n        pass\n"
        "    def act(self, obs):\n        return [1.0, 2.0, 0.0, 3.0, 4.0]\n"
    )
    dist = tmp_path / "plugin_policies-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: plugin-policies\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[lgrasp_env.policies]\nfixed = plugin_policies:Fixed\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    from benchmarks.running.policy_loading import valid_policy_names

    assert "fixed" in valid_policy_names()
    assert load_policy("fixed").act({}) == [1.0, 2.0, 0.0, 3.0, 4.0]
    assert load_policy("plugin_policies:Fixed").name == "fixed"
    with pytest.raises(UnknownNameError, match="'Fixd'.*Did you mean 'Fixed'"):
        load_policy("plugin_policies:Fixd")
    with pytest.raises(TypeError, match="without a reset\\(\\) method"):
        load_policy("builtins:dict")


@needs_env
def test_a_checkpoint_file_spec_runs_as_its_registered_name(tmp_path: Path) -> None:
    # The committed ggcnn by path (run in worker processes) and by name: the same episodes.
    path = os.path.relpath(ROOT / "policies" / "checkpoints" / "ggcnn.pt")

    def run_as(spec: str, workers: int) -> Path:
        config = RunConfig(policies=(spec,), envs=ENVS, episodes=EPISODES, seed=SEED,
                           out=tmp_path / str(workers), workers=workers, verify=0, quiet=True,
                           gallery=0)  # fmt: skip
        return run(config)

    by_path, by_name = run_as(path, workers=2), run_as("ggcnn", workers=1)
    from_path = _outcomes(by_path / "episodes.jsonl")
    from_name = _outcomes(by_name / "episodes.jsonl")
    assert [r.pop("policy") for r in from_path] == [path] * len(ENVS) * EPISODES
    for r in from_name:
        r.pop("policy")
    assert from_path == from_name
    from policies.lgd_policy import LGDPolicy

    assert isinstance(load_policy(str(ROOT / "policies/checkpoints/lgd.pt")), LGDPolicy)
    with pytest.raises(AssetError, match="no-such.pt does not exist"):
        load_policy("runs/no-such.pt")


def test_summary_table_shape_and_paired_test_from_records() -> None:
    from benchmarks.report import summary_markdown

    envs = ["LangGrasp-Single-v0", "LangGrasp-Cluttered-v0"]
    outcomes = {  # (policy, env) → successes on seeds 0..9
        ("graspmamba", envs[0]): [True] * 9 + [False],
        ("graspmamba", envs[1]): [True] * 6 + [False] * 4,
        ("grconvnet", envs[0]): [False] * 8 + [True] * 2,
        ("grconvnet", envs[1]): [True] * 6 + [False] * 4,
    }
    records = [
        {"env_id": env, "policy": policy, "seed": seed, "success": ok,
         "failure_reason": None if ok else ("wrong_object" if seed % 2 else "missed"),
         "timings": {"policy_s": 0.02 if policy == "graspmamba" else 0.01}}
        for (policy, env), column in outcomes.items()
        for seed, ok in enumerate(column)
    ]  # fmt: skip
    text = summary_markdown(records, ["graspmamba", "grconvnet"], envs, "t")
    assert "| Policy | Single | Cluttered | Policy time (ms) |" in text
    assert (
        "| graspmamba | **0.90** [0.60, 0.98] (n=10) | **0.60** [0.31, 0.83] (n=10) | 20.00 |"
        in text
    )
    assert "| grconvnet | 0.20 [0.06, 0.51] (n=10) | 0.60 [0.31, 0.83] (n=10) | 10.00 |" in text
    # Seeds 0-7: only graspmamba; seed 9: only grconvnet. p = 2 * (1 + 9) / 2**9 = 0.039.
    assert "| Single | graspmamba | grconvnet | 8 | 1 | 0.039 |" in text
    assert "| Cluttered | graspmamba | grconvnet | 0 | 0 | 1.000 |" in text
    assert "| grconvnet | Single | 8 | missed 4, wrong_object 4 |" in text
    assert "underpowered" in text
