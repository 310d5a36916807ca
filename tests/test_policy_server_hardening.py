"""Policy-server outages: a configurable client timeout, outage records kept apart from the
policy's own errors and run again on resume, and sessions of vanished clients expiring."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from benchmarks.policy_server import (
    PolicyServer,
    PolicyUnavailableError,
    RemotePolicy,
    split_address,
)
from benchmarks.run import RunConfig, run
from benchmarks.running.episode_runner import EpisodeRunner, EpisodeTask
from benchmarks.running.results_store import ResultsStore, read_records

zmq = pytest.importorskip("zmq")
ROOT = Path(__file__).resolve().parent.parent

FLAKY = """
import time
from pathlib import Path
from policies.random_policy import RandomPolicy

FLAG = Path({flag!r})

class Flaky:
    name = "flaky"
    def __init__(self):
        self.inner = RandomPolicy()
    def seed_episode(self, seed):
        self.inner.seed_episode(seed)
    def reset(self, env):
        pass
    def act(self, obs):
        if FLAG.exists():  # the server "hangs" past the client's timeout
            time.sleep(3)
        return self.inner.act(obs)
"""


def test_timeout_is_part_of_the_spec_and_checked():
    assert split_address("tcp://127.0.0.1:5555") == ("tcp://127.0.0.1:5555", 30.0)
    assert split_address("tcp://127.0.0.1:5555?timeout=2.5") == ("tcp://127.0.0.1:5555", 2.5)
    with pytest.raises(ValueError, match=r"timeout must be a number of seconds > 0, got '-1'"):
        split_address("tcp://127.0.0.1:5555?timeout=-1")
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['tmeout'\]; valid: timeout"):
        split_address("tcp://127.0.0.1:5555?tmeout=3")


def _silent_server() -> tuple[object, str]:
    """A ROUTER socket that accepts connections and never answers (a hung server)."""
    socket = zmq.Context.instance().socket(zmq.ROUTER)
    socket.setsockopt(zmq.LINGER, 0)
    port = socket.bind_to_random_port("tcp://127.0.0.1")
    return socket, f"tcp://127.0.0.1:{port}"


def test_an_unanswering_server_is_an_outage_within_the_spec_timeout():
    socket, address = _silent_server()
    try:
        start = time.perf_counter()
        with pytest.raises(PolicyUnavailableError, match=r"did not answer 'hello' within 0\.5 s"):
            RemotePolicy(f"{address}?timeout=0.5")
        assert time.perf_counter() - start < 5
        runner = EpisodeRunner(policy_specs={"remote": f"{address}?timeout=0.5"})
        record = runner.run(EpisodeTask("LangGrasp-Single-v0", "primitives", "all", "remote", 0))
        runner.close()
    finally:
        socket.close()
    assert record["failure_reason"] == "policy_unavailable"
    assert "PolicyUnavailableError" in record["error"]


def test_outage_records_are_retried_by_the_store_but_results_are_not(tmp_path: Path):
    base = {"env_id": "E", "object_set": "primitives", "object_split": "all", "policy": "p"}
    with ResultsStore(tmp_path) as store:
        store.append({**base, "seed": 0, "success": False, "failure_reason": "policy_unavailable"})
        store.append({**base, "seed": 1, "success": False, "failure_reason": "policy_error"})
        store.append({**base, "seed": 2, "success": False, "failure_reason": "env_error"})
    keys = [("E", "primitives", "all", "p", s) for s in range(3)]
    with ResultsStore(tmp_path) as store:
        assert [k in store for k in keys] == [False, True, False]
        assert store.append({**base, "seed": 0, "success": True, "failure_reason": None})
        assert not store.append({**base, "seed": 1, "success": True, "failure_reason": None})
        store.finalize()
    with ResultsStore(tmp_path) as store:
        assert [k in store for k in keys] == [True, True, False]
        assert [r["failure_reason"] for r in store.records()] == [None, "policy_error", "env_error"]


def test_vanished_clients_sessions_expire():
    server = PolicyServer("random", "tcp://127.0.0.1:0", session_ttl_s=0.5)
    thread = threading.Thread(target=server.serve_forever, kwargs={"max_requests": 21})
    thread.start()
    try:
        for _ in range(20):
            client = RemotePolicy(f"{server.address}?timeout=10")
            client._socket.close()  # dies without "close"
        assert server.sessions == 20
        time.sleep(1.0)
        RemotePolicy(f"{server.address}?timeout=10").close()  # the 21st request
        thread.join(timeout=10)
    finally:
        server.close()
    assert server.sessions <= 1  # the 20 vanished ones expired before the new one came


def test_outage_then_resume_reruns_only_the_outage_episodes(tmp_path: Path):
    flag = tmp_path / "hang"
    flag.touch()
    policy_file = tmp_path / "flaky.py"
    policy_file.write_text(FLAKY.format(flag=str(flag)))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    server = subprocess.Popen(
        [sys.executable, "-m", "benchmarks.policy_server", "--policy", f"{policy_file}:Flaky",
         "--address", "tcp://127.0.0.1:0"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        address = server.stdout.readline().strip().rsplit(" ", 1)[-1]
        spec = f"{address}?timeout=1"
        config = RunConfig(policies=(spec,), envs=("LangGrasp-Single-v0",), episodes=2, seed=0,
                           out=tmp_path / "run", verify=0, quiet=True, gallery=0)  # fmt: skip
        run(config)
        first = list(read_records(tmp_path / "run" / "episodes.jsonl"))
        assert [r["failure_reason"] for r in first] == ["policy_unavailable"] * 2
        assert "within 1 s" in first[0]["error"]
        flag.unlink()  # the server is back
        time.sleep(3)  # let it finish the requests it was stuck on
        run(config)
    finally:
        server.send_signal(signal.SIGINT)
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
    header = json.loads((tmp_path / "run" / "run.json").read_text())
    assert header["episodes_run"] == 2
    again = list(read_records(tmp_path / "run" / "episodes.jsonl"))
    assert len(again) == 2
    assert all(r["failure_reason"] not in ("policy_unavailable", "policy_error") for r in again)
    assert all(len(r["action"]) == 5 for r in again)
