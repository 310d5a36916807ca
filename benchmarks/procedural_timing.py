"""Reset / episode wall time and RSS of a procedural env against the pool size.

``python -m benchmarks.procedural_timing --pools 20 1000 10000 --episodes 10``: each pool
runs the same seeds twice, a first pass that builds what the episodes draw (first use) and a
timed pass on the cache, in a new env (see ``measure``); one process per pool so the RSS is
that env's alone.
"""

from __future__ import annotations

import contextlib
import gc
import json
import resource
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass


@dataclass(frozen=True)
class TimingArgs:
    pools: tuple[int, ...] = (20, 1000, 10000)
    """Pool sizes to compare."""
    episodes: int = 10
    """Timed episodes per env id and pool."""
    envs: tuple[str, ...] = ("LangGrasp-Single-v0", "LangGrasp-Cluttered-v0")
    """Env ids to time (e.g. the -v1 ids, whose packed layout rejects fewer layouts)."""


@contextlib.contextmanager
def phase_cpu(totals: dict[str, float]):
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


def measure(
    pool: int,
    episodes: int,
    per_episode: bool | None,
    envs: tuple[str, ...] = ("LangGrasp-Single-v0", "LangGrasp-Cluttered-v0"),
) -> dict:
    """Mean and median reset and step seconds (wall and process CPU) on the cached pass,
    mean physics steps, and the process's peak RSS."""
    import gymnasium as gym

    import lgrasp_env  # noqa: F401
    import policies
    from benchmarks.episode_timing import resident_mb
    from lgrasp_env.objects.object_set import load_object_set
    from lgrasp_env.scene.one_time_compile import release_free_heap

    result: dict = {"pool": pool, "compile_per_episode": per_episode}
    objects = load_object_set("procedural", pool_size=pool)
    oracle = policies.load("oracle")
    env_rss_mb = 0.0  # largest resident memory after a timed pass, before that env's close
    for env_id in envs:
        # Pass 1 builds (or loads) what seeds 0..episodes draw. Pass 2 is timed in a new
        # env, so nothing the env keeps in memory between episodes is warm except what seed
        # ``episodes`` (a first, untimed reset: GL context, first compile) drew; MuJoCo's
        # process-wide asset cache stays warm, as it is in a long run over a small pool.
        for timed in (False, True):
            env = gym.make(env_id, object_set=objects)
            if per_episode is not None:  # rebuild the builder in the requested mode
                from lgrasp_env.scene.scene_builder import SceneBuilder

                u = env.unwrapped
                u.builder = SceneBuilder(
                    u.arena, u.object_pool, u.builder._materialize, per_episode
                )
            seeds = [episodes, *range(episodes)] if timed else range(episodes + 1)
            # (reset wall, reset CPU, step wall, step CPU) seconds, physics steps of both
            times = []
            phases: dict[str, float] = {}
            with phase_cpu(phases) if timed else contextlib.nullcontext():
                for seed in seeds:
                    wall, cpu = time.perf_counter(), time.process_time()
                    obs, info = env.reset(seed=seed)
                    reset = (time.perf_counter() - wall, time.process_time() - cpu)
                    oracle.reset(env.unwrapped)
                    wall, cpu = time.perf_counter(), time.process_time()
                    _, _, _, _, step = env.step(oracle.act(obs))
                    stepped = (time.perf_counter() - wall, time.process_time() - cpu)
                    physics = (info["physics_steps"], step["physics_steps"])
                    times.append((*reset, *stepped, *physics))
            if timed:  # one env's memory: the earlier envs of this process are freed below
                env_rss_mb = max(env_rss_mb, resident_mb())
            env.close()
            del env
            gc.collect()  # an env's model and spec sit in reference cycles
            release_free_heap()  # so the next env's RSS is its own, not the freed heap's
        # Process CPU time as well: other jobs on the machine distort it far less than wall.
        means = [sum(column) / episodes for column in zip(*times[1:], strict=True)]
        # The pools draw other objects for the same seeds, which settle for other lengths:
        # the physics step counts say how much of a difference is the scenes'.
        names = ("reset_s", "reset_cpu_s", "step_s", "step_cpu_s", "reset_steps", "step_steps")
        result[env_id] = {name: round(value, 4) for name, value in zip(names, means, strict=True)}
        # Seed ``episodes`` ran first in the timed pass too: its phases are in the totals,
        # so they are shared over episodes + 1 resets.
        for phase, seconds in phases.items():
            result[env_id][f"{phase}_cpu_s"] = round(seconds / (episodes + 1), 4)
        # Medians too: a few scenes that take many layout attempts dominate a 10-50 seed mean.
        medians = [statistics.median(column) for column in zip(*times[1:], strict=True)]
        for name, value in zip(names[:4], medians, strict=False):
            result[env_id][f"{name}_median"] = round(value, 4)
    result["env_rss_mb"] = round(env_rss_mb)
    result["max_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    import mujoco

    # Decoded meshes and textures MuJoCo keeps for recompiles (process-wide, capped).
    result["asset_cache_mb"] = round(mujoco.mj_getCacheSize(mujoco.mj_getCache()) / 2**20)
    return result


def main(args: TimingArgs) -> None:
    # The smallest pool once as one shared model (today's path for small sets), then every
    # pool compiled per episode (the default for a set that builds at first use).
    runs = [(min(args.pools), False)] + [(p, None) for p in args.pools]
    for pool, mode in runs:
        code = (
            "import json, benchmarks.procedural_timing as t; "
            f"print(json.dumps(t.measure({pool}, {args.episodes}, {mode}, {args.envs!r})))"
        )
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        )
        print(json.dumps(json.loads(out.stdout.strip().splitlines()[-1])), flush=True)


if __name__ == "__main__":
    import tyro

    main(tyro.cli(TimingArgs))
