"""Run episode tasks serially, on a local process pool, or on Ray; records stream back.

Each worker process owns one ``EpisodeRunner`` (one env per env id, built once), supervised
from here (``benchmarks.running.supervised_runner``). Because an episode is fully determined by its
``EpisodeTask``, the backend and worker count change only the order in which records arrive,
never their content; the results store sorts them at the end.
Processes are started with the ``spawn`` method, which does not inherit the parent's MuJoCo,
EGL or torch state (forking those is a known source of deadlocks).
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from typing import Any, Literal

from benchmarks.running.episode_runner import EpisodeTask
from benchmarks.running.supervised_runner import (
    DEFAULT_POLICY_TIMEOUT_S,
    SupervisedRunner,
    limit_threads,
    run_supervised,
)
from lgrasp_env.exceptions import UnknownNameError
from lgrasp_env.paths import PROJECT_ROOT

Backend = Literal["process", "ray"]
BACKENDS = ("process", "ray")


def run_tasks(
    tasks: Sequence[EpisodeTask],
    workers: int = 1,
    backend: Backend = "process",
    env_kwargs: dict[str, Any] | None = None,
    ray_address: str | None = None,
    policy_specs: dict[str, str] | None = None,
    policy_timeout: float | None = DEFAULT_POLICY_TIMEOUT_S,
) -> Iterator[dict[str, Any]]:
    """Yield one record per task, in completion order.

    ``policy_specs`` maps a task's policy label to the spec its worker loads (default: the
    label itself). Every episode runs in a supervised worker process, even with one worker:
    a policy slower than ``policy_timeout`` seconds (None: no limit) or one that kills its
    process costs that episode only (``policy_timeout`` / ``policy_crash`` records).
    """
    if backend not in BACKENDS:
        raise UnknownNameError("backend", backend, BACKENDS)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if not tasks:
        return
    specs = dict(policy_specs or {})
    if backend == "ray":
        yield from _run_ray(tasks, workers, env_kwargs or {}, specs, ray_address, policy_timeout)
    else:
        yield from run_supervised(tasks, workers, env_kwargs, specs, policy_timeout)


def _run_ray(
    tasks: Sequence[EpisodeTask],
    workers: int,
    env_kwargs: dict[str, Any],
    policy_specs: dict[str, str],
    address: str | None,
    policy_timeout: float | None,
) -> Iterator[dict[str, Any]]:
    try:
        import ray
        from ray.util import ActorPool
    except ImportError as error:
        raise ImportError(
            "the ray backend needs Ray: pip install 'lgrasp-env[cluster]' (or pip install ray)"
        ) from error

    started_here = not ray.is_initialized()
    if started_here:
        # Workers import the project from its checkout, wherever Ray starts them.
        pythonpath = os.pathsep.join(
            p for p in (str(PROJECT_ROOT), os.environ.get("PYTHONPATH")) if p
        )
        runtime_env = {"env_vars": {"PYTHONPATH": pythonpath, "OMP_NUM_THREADS": "1"}}
        if address is None:
            ray.init(
                num_cpus=workers,
                runtime_env=runtime_env,
                include_dashboard=False,
                log_to_driver=False,
            )
        else:
            ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
    try:
        actor_cls = ray.remote(num_cpus=1)(_RayEpisodeActor)
        actors = [
            actor_cls.remote(env_kwargs, policy_specs, policy_timeout) for _ in range(workers)
        ]
        pool = ActorPool(actors)
        yield from pool.map_unordered(lambda actor, task: actor.run.remote(task), list(tasks))
    finally:
        if started_here:
            ray.shutdown()


class _RayEpisodeActor:
    """A Ray actor holding one supervised worker (wrapped with ``ray.remote`` at use)."""

    def __init__(
        self,
        env_kwargs: dict[str, Any],
        policy_specs: dict[str, str],
        policy_timeout: float | None,
    ):
        limit_threads()
        self.runner = SupervisedRunner(env_kwargs, policy_specs, policy_timeout)

    def run(self, task: EpisodeTask) -> dict[str, Any]:
        return self.runner.run(task)
