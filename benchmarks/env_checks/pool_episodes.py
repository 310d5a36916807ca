"""One procedural pool's timed episodes, and the process that runs them on request.

``benchmarks.procedural_timing`` compares pools of different sizes. Each pool's env lives in a
process of its own (so its RSS and MuJoCo's process-wide asset cache are that pool's alone);
with ``--interleave`` the parent asks the pools' processes for one episode at a time in turn,
so a drift of the machine's speed (15-20 % within minutes here) falls on every pool alike
instead of on whichever pool ran during the slow spell.
"""

from __future__ import annotations

import contextlib
import gc
import statistics
import time
import traceback
from collections.abc import Iterator, Sequence
from typing import Any

# (reset wall, reset CPU, step wall, step CPU) seconds, then the physics steps of both.
EpisodeTimes = tuple[float, float, float, float, int, int]
TIME_NAMES = ("reset_s", "reset_cpu_s", "step_s", "step_cpu_s", "reset_steps", "step_steps")


@contextlib.contextmanager
def phase_cpu(totals: dict[str, float]) -> Iterator[dict[str, float]]:
    """Add the process CPU seconds of a reset's phases to ``totals`` while active: the
    per-episode compile, the placement draws and the settling of every layout attempt
    (rejected ones included, which the env's ``physics_steps`` do not count)."""
    from lgrasp_env.envs import episode_builder
    from lgrasp_env.scene.scene_builder import SceneBuilder

    targets = [
        (SceneBuilder, "_compile_episode", "compile"),
        (episode_builder, "sample_placements", "placement"),
        (episode_builder, "settle", "settle"),
    ]
    originals = [getattr(owner, name) for owner, name, _ in targets]

    def timed(function, phase):
        def wrapper(*args, **kwargs):
            start = time.process_time()
            try:
                return function(*args, **kwargs)
            finally:
                totals[phase] = totals.get(phase, 0.0) + time.process_time() - start

        return wrapper

    for (owner, name, phase), original in zip(targets, originals, strict=True):
        setattr(owner, name, timed(original, phase))
    try:
        yield totals
    finally:
        for (owner, name, _), original in zip(targets, originals, strict=True):
            setattr(owner, name, original)


def make_env(env_id: str, objects, per_episode: bool | None):
    """The env on ``objects``; ``per_episode`` False/True forces one shared model or a compile
    per episode, None keeps the set's default."""
    import gymnasium as gym

    import lgrasp_env  # noqa: F401

    env = gym.make(env_id, object_set=objects)
    if per_episode is not None:  # rebuild the builder in the requested mode
        from lgrasp_env.scene.scene_builder import SceneBuilder

        u = env.unwrapped
        u.builder = SceneBuilder(u.arena, u.object_pool, u.builder._materialize, per_episode)
    return env


def timed_episode(env, oracle, seed: int) -> EpisodeTimes:
    """One oracle episode: wall and CPU seconds of its reset and of its step."""
    wall, cpu = time.perf_counter(), time.process_time()
    obs, info = env.reset(seed=seed)
    reset = (time.perf_counter() - wall, time.process_time() - cpu)
    oracle.reset(env.unwrapped)
    wall, cpu = time.perf_counter(), time.process_time()
    _, _, _, _, step = env.step(oracle.act(obs))
    stepped = (time.perf_counter() - wall, time.process_time() - cpu)
    return (*reset, *stepped, int(info["physics_steps"]), int(step["physics_steps"]))


def close_env(env) -> None:
    """Close and free an env, so the next env's RSS is its own, not the freed heap's."""
    from lgrasp_env.scene.one_time_compile import release_free_heap

    env.close()
    del env
    gc.collect()  # an env's model and spec sit in reference cycles
    release_free_heap()


def summarize(times: Sequence[EpisodeTimes], phases: dict[str, float], resets: int) -> dict:
    """Means (and medians of the seconds) of timed episodes; ``phases`` totals over ``resets``
    resets (the untimed first reset of a timed env is in them)."""
    means = [sum(column) / len(times) for column in zip(*times, strict=True)]
    out = {name: round(value, 4) for name, value in zip(TIME_NAMES, means, strict=True)}
    for phase, seconds in phases.items():
        out[f"{phase}_cpu_s"] = round(seconds / resets, 4)
    # Medians too: a few scenes that take many layout attempts dominate a 10-50 seed mean.
    for name, column in zip(TIME_NAMES[:4], zip(*times, strict=True), strict=False):
        out[f"{name}_median"] = round(statistics.median(column), 4)
    return out


class PoolEpisodes:
    """One pool's timed episodes, an env id at a time, in this process.

    ``prepare(env_id)`` runs seeds 0..episodes once untimed in a first env, which builds (or
    loads) what they draw, closes it, and opens a new env for the timed pass, whose first
    reset (seed ``episodes``: GL context, first compile) is untimed too. Nothing the env
    keeps between episodes is warm then; MuJoCo's process-wide asset cache is, as in a long
    run over a small pool. ``episode(seed)`` times one; ``finish()`` closes the env and says
    its reset phases' CPU and resident memory.
    """

    def __init__(self, pool: int, per_episode: bool | None, episodes: int):
        import policies
        from lgrasp_env.objects.object_set import load_object_set

        self.pool, self.per_episode, self.episodes = pool, per_episode, episodes
        self.objects = load_object_set("procedural", pool_size=pool)
        self.oracle = policies.load("oracle")
        self._env = None
        self._phases: dict[str, float] = {}
        self._timing = contextlib.ExitStack()

    def prepare(self, env_id: str) -> None:
        if self._env is not None:
            raise RuntimeError("finish() the previous env id first")
        first = make_env(env_id, self.objects, self.per_episode)
        for seed in range(self.episodes + 1):
            timed_episode(first, self.oracle, seed)
        close_env(first)
        self._env, self._phases = make_env(env_id, self.objects, self.per_episode), {}
        self._timing.enter_context(phase_cpu(self._phases))
        timed_episode(self._env, self.oracle, self.episodes)

    def episode(self, seed: int) -> EpisodeTimes:
        if self._env is None:
            raise RuntimeError("prepare(env_id) first")
        return timed_episode(self._env, self.oracle, seed)

    def finish(self) -> dict[str, Any]:
        """``phases``: CPU seconds of each reset phase over the timed env's resets (its first
        included); ``env_rss_mb``: resident memory before the close (earlier envs of this
        process closed and their freed heap returned, not their fragments)."""
        from benchmarks.episode_timing import resident_mb

        self._timing.close()
        summary = {"phases": dict(self._phases), "env_rss_mb": resident_mb()}
        close_env(self._env)
        self._env = None
        return summary

    def process_summary(self) -> dict[str, float]:
        """The process's peak RSS and MuJoCo's asset cache (process-wide, capped), MiB."""
        import resource

        import mujoco

        cache = mujoco.mj_getCacheSize(mujoco.mj_getCache())
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        return {"max_rss_mb": peak, "asset_cache_mb": cache / 2**20}


def serve(connection, pool: int, per_episode: bool | None, episodes: int) -> None:
    """A pool's process (spawned), driving a ``PoolEpisodes``: ``("prepare", env_id)`` is
    answered ``("ready", None)``, ``("episode", seed)`` with that seed's ``EpisodeTimes``,
    ``("finish", None)`` and ``("stop", None)`` (which ends it) with their summaries. Any error
    is answered as ``("error", traceback)``."""
    try:
        timing = PoolEpisodes(pool, per_episode, episodes)
        while True:
            command, value = connection.recv()
            if command == "prepare":
                timing.prepare(value)
                connection.send(("ready", None))
            elif command == "episode":
                connection.send(("times", timing.episode(int(value))))
            elif command == "finish":
                connection.send(("finished", timing.finish()))
            elif command == "stop":
                connection.send(("stopped", timing.process_summary()))
                return
            else:
                raise ValueError(f"unknown command {command!r}")
    except BaseException:  # the parent names the pool and raises
        connection.send(("error", traceback.format_exc()))
