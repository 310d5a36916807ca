"""Run episode tasks serially, on a local process pool, or on Ray; records stream back.

Each worker owns one ``EpisodeRunner`` (one env per env id, built once). Because an episode
is fully determined by its ``EpisodeTask``, the backend and worker count change only the
order in which records arrive, never their content; the results store sorts them at the end.
Processes are started with the ``spawn`` method, which does not inherit the parent's MuJoCo,
EGL or torch state (forking those is a known source of deadlocks).
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from typing import Any, Literal

from benchmarks.episode_runner import EpisodeRunner, EpisodeTask
from lgrasp_env.exceptions import UnknownNameError
from lgrasp_env.paths import PROJECT_ROOT

Backend = Literal["process", "ray"]
BACKENDS = ("process", "ray")

_WORKER: EpisodeRunner | None = None


def _limit_threads() -> None:
    # One episode per core: BLAS/torch thread pools would only oversubscribe the CPU.
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def _init_worker(env_kwargs: dict[str, Any], policy_specs: dict[str, str]) -> None:
    global _WORKER
    _limit_threads()
    _WORKER = EpisodeRunner(env_kwargs, policy_specs)


def _run_in_worker(task: EpisodeTask) -> dict[str, Any]:
    assert _WORKER is not None, "worker used before _init_worker"
    return _WORKER.run(task)


def run_tasks(
    tasks: Sequence[EpisodeTask],
    workers: int = 1,
    backend: Backend = "process",
    env_kwargs: dict[str, Any] | None = None,
    ray_address: str | None = None,
    policy_specs: dict[str, str] | None = None,
) -> Iterator[dict[str, Any]]:
    """Yield one record per task, in completion order.

    ``policy_specs`` maps a task's policy label to the spec its worker loads (default: the
    label itself).
    """
    if backend not in BACKENDS:
        raise UnknownNameError("backend", backend, BACKENDS)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if not tasks:
        return
    specs = dict(policy_specs or {})
    if backend == "ray":
        yield from _run_ray(tasks, workers, env_kwargs or {}, specs, ray_address)
    elif workers == 1:
        runner = EpisodeRunner(env_kwargs, specs)
        try:
            for task in tasks:
                yield runner.run(task)
        finally:
            runner.close()
    else:
        yield from _run_pool(tasks, workers, env_kwargs or {}, specs)


def _run_pool(
    tasks: Sequence[EpisodeTask],
    workers: int,
    env_kwargs: dict[str, Any],
    policy_specs: dict[str, str],
) -> Iterator[dict[str, Any]]:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=workers,
        mp_context=context,
        initializer=_init_worker,
        initargs=(env_kwargs, policy_specs),
    ) as pool:
        # A bounded window of in-flight tasks: Ctrl-C then loses little queued work.
        pending = set()
        queue = iter(tasks)
        for task in queue:
            pending.add(pool.submit(_run_in_worker, task))
            if len(pending) >= 4 * workers:
                break
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                yield future.result()
                next_task = next(queue, None)
                if next_task is not None:
                    pending.add(pool.submit(_run_in_worker, next_task))


def _run_ray(
    tasks: Sequence[EpisodeTask],
    workers: int,
    env_kwargs: dict[str, Any],
    policy_specs: dict[str, str],
    address: str | None,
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
        actors = [actor_cls.remote(env_kwargs, policy_specs) for _ in range(workers)]
        pool = ActorPool(actors)
        yield from pool.map_unordered(lambda actor, task: actor.run.remote(task), list(tasks))
    finally:
        if started_here:
            ray.shutdown()


class _RayEpisodeActor:
    """A Ray actor holding one EpisodeRunner (wrapped with ``ray.remote`` at use)."""

    def __init__(self, env_kwargs: dict[str, Any], policy_specs: dict[str, str]):
        _limit_threads()
        self.runner = EpisodeRunner(env_kwargs, policy_specs)

    def run(self, task: EpisodeTask) -> dict[str, Any]:
        return self.runner.run(task)
