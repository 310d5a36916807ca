"""Episodes in a supervised child process: a hung or crashing policy costs one episode.

A ``SupervisedRunner`` keeps one spawned worker process holding an ``EpisodeRunner``. The
worker tells the parent when the policy's turn starts and ends; the parent waits on the pipe
and, when the policy runs past ``policy_timeout`` or the worker dies (``os._exit``, a
segfault, the OOM killer), kills what is left, records the episode as ``policy_timeout``,
``policy_crash`` or (death outside the policy's turn) ``env_error``, and starts a fresh
worker for the next task. ``run_supervised`` drives several of them at once.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Iterator, Sequence
from multiprocessing.connection import Connection, wait
from typing import Any

from benchmarks.running.episode_runner import (
    ENV_ERROR,
    POLICY_CRASH,
    POLICY_TIMEOUT,
    EpisodeRunner,
    EpisodeTask,
)

DEFAULT_POLICY_TIMEOUT_S = 120.0


def limit_threads() -> None:
    """One episode per core: BLAS/torch thread pools would only oversubscribe the CPU."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def _die_with_parent() -> None:
    """Linux: the kernel kills this worker when its parent dies (even by ``kill -9``), so a
    hung policy cannot outlive the run."""
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(pr_set_pdeathsig, signal.SIGKILL)


def _worker_main(
    conn: Connection, env_kwargs: dict[str, Any], policy_specs: dict[str, str]
) -> None:
    _die_with_parent()
    # Ctrl-C is the parent's to handle (it stops the run and then this worker); here it would
    # only turn the episode in flight into a spurious crash record.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    limit_threads()

    def report_phase(phase: str, record: dict[str, Any]) -> None:
        conn.send(("phase", phase, record))

    runner = EpisodeRunner(env_kwargs, policy_specs, phase_hook=report_phase)
    try:
        while True:
            try:
                task = conn.recv()
            except EOFError:
                return
            if task is None:
                return
            conn.send(("record", None, runner.run(task)))
    finally:
        runner.close()


class SupervisedRunner:
    """Runs tasks one at a time in a worker process it restarts after every casualty."""

    def __init__(
        self,
        env_kwargs: dict[str, Any] | None = None,
        policy_specs: dict[str, str] | None = None,
        policy_timeout: float | None = DEFAULT_POLICY_TIMEOUT_S,
    ):
        if policy_timeout is not None and not policy_timeout > 0:
            raise ValueError(f"policy_timeout must be > 0 seconds (or None), got {policy_timeout}")
        self.env_kwargs = dict(env_kwargs or {})
        self.policy_specs = dict(policy_specs or {})
        self.policy_timeout = policy_timeout
        self._process: Any = None
        self._conn: Connection | None = None
        self.task: EpisodeTask | None = None
        self._partial: dict[str, Any] = {}
        self._phase: str | None = None
        self._policy_deadline: float | None = None
        self._sent_at = 0.0

    # -- the worker --------------------------------------------------------------------------
    def _start(self) -> None:
        context = multiprocessing.get_context("spawn")
        parent, child = context.Pipe()
        self._process = context.Process(
            target=_worker_main,
            args=(child, self.env_kwargs, self.policy_specs),
            daemon=True,
        )
        self._process.start()
        child.close()
        self._conn = parent

    def _kill(self) -> None:
        if self._process is not None:
            self._process.kill()
            self._process.join()
            self._process = None
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    @property
    def connection(self) -> Connection | None:
        return self._conn

    @property
    def busy(self) -> bool:
        return self.task is not None

    # -- one task ----------------------------------------------------------------------------
    def submit(self, task: EpisodeTask) -> None:
        if self.task is not None:
            raise RuntimeError("a supervised worker runs one task at a time")
        if self._process is None or not self._process.is_alive():
            self._kill()
            self._start()
        assert self._conn is not None
        self.task, self._partial, self._phase, self._policy_deadline = task, {}, None, None
        self._sent_at = time.perf_counter()
        self._conn.send(task)

    def seconds_to_deadline(self) -> float | None:
        """How long the policy may still take (None: not in the policy's turn, or no limit)."""
        if self._policy_deadline is None:
            return None
        return max(0.0, self._policy_deadline - time.perf_counter())

    def poll(self) -> dict[str, Any] | None:
        """Process what the worker sent; the finished record, or None while it runs."""
        assert self.task is not None and self._conn is not None
        try:
            while self._conn.poll():
                kind, phase, payload = self._conn.recv()
                if kind == "record":
                    return self._finish(payload)
                self._partial, self._phase = payload, phase
                if phase == "policy" and self.policy_timeout is not None:
                    self._policy_deadline = time.perf_counter() + self.policy_timeout
                else:
                    self._policy_deadline = None
        except (EOFError, OSError):
            return self._casualty(self._died())
        if self._policy_deadline is not None and time.perf_counter() >= self._policy_deadline:
            self._kill()
            return self._casualty(
                (
                    POLICY_TIMEOUT,
                    f"the policy did not answer within {self.policy_timeout:g} s "
                    "(--policy-timeout); its worker was stopped",
                )
            )
        if not self._process.is_alive() and not self._conn.poll():
            return self._casualty(self._died())
        return None

    def _died(self) -> tuple[str, str]:
        in_policy = self._phase == "policy"
        self._process.join(timeout=5)
        code = self._process.exitcode
        self._kill()
        whose = "the policy" if in_policy else "the env"
        reason = POLICY_CRASH if in_policy else ENV_ERROR
        return reason, f"the worker process died during {whose}'s turn (exit code {code})"

    def _casualty(self, outcome: tuple[str, str]) -> dict[str, Any]:
        reason, message = outcome
        assert self.task is not None
        task = self.task
        record: dict[str, Any] = {
            **task.record_fields(),
            **self._partial,
            "success": False,
            "failure_reason": reason,
            "error": message,
            "timings": {"episode_s": time.perf_counter() - self._sent_at},
        }
        return self._finish(record)

    def _finish(self, record: dict[str, Any]) -> dict[str, Any]:
        self.task, self._partial, self._phase, self._policy_deadline = None, {}, None, None
        return record

    def run(self, task: EpisodeTask) -> dict[str, Any]:
        """Run one task to its record (never raises for what the policy or env does)."""
        self.submit(task)
        while True:
            record = self.poll()
            if record is not None:
                return record
            assert self._conn is not None
            wait([self._conn, self._process.sentinel], timeout=self.seconds_to_deadline())

    def close(self) -> None:
        if self._conn is not None and self._process is not None and self._process.is_alive():
            try:
                self._conn.send(None)
                self._process.join(timeout=5)  # an idle worker exits at once
            except OSError:
                pass
        self._kill()


def run_supervised(
    tasks: Sequence[EpisodeTask],
    workers: int,
    env_kwargs: dict[str, Any] | None = None,
    policy_specs: dict[str, str] | None = None,
    policy_timeout: float | None = DEFAULT_POLICY_TIMEOUT_S,
) -> Iterator[dict[str, Any]]:
    """Yield one record per task, in completion order, from ``workers`` supervised workers."""
    runners = [SupervisedRunner(env_kwargs, policy_specs, policy_timeout) for _ in range(workers)]
    queue = iter(tasks)
    try:
        for runner in runners:
            task = next(queue, None)
            if task is not None:
                runner.submit(task)
        while any(r.busy for r in runners):
            busy = [r for r in runners if r.busy]
            deadlines = [d for r in busy if (d := r.seconds_to_deadline()) is not None]
            handles: list[Any] = []
            for r in busy:
                handles += [r.connection, r._process.sentinel]
            wait(handles, timeout=min(deadlines) if deadlines else None)
            for runner in busy:
                record = runner.poll()
                if record is None:
                    continue
                yield record
                task = next(queue, None)
                if task is not None:
                    runner.submit(task)
    finally:
        for runner in runners:
            runner.close()
