"""Reset / episode wall time and RSS of a procedural env against the pool size.

``python -m benchmarks.procedural_timing --pools 20 1000 10000 --episodes 10``: each pool
runs the same seeds twice, a first pass that builds what the episodes draw (first use) and a
timed pass on the cache, in a new env; each pool in a process of its own, so the RSS is that
env's alone. The smallest pool also runs once on one shared model (the default path of a
small set). By default the pools' processes take turns episode by episode (``--interleave``;
the order reverses every seed), so a change of the machine's speed during the run falls on
every pool alike; ``--no-interleave`` runs one pool's process after the other (``measure``).
The last table divides each pool's means by the smallest pool's on the same path; its step
column is a control: the grasp step does not depend on the pool.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import resource
import subprocess
import sys
from dataclasses import dataclass

from benchmarks.env_checks.pool_episodes import (
    close_env,
    make_env,
    phase_cpu,
    serve,
    summarize,
    timed_episode,
)


@dataclass(frozen=True)
class TimingArgs:
    pools: tuple[int, ...] = (20, 1000, 10000)
    """Pool sizes to compare."""
    episodes: int = 10
    """Timed episodes per env id and pool."""
    envs: tuple[str, ...] = ("LangGrasp-Single-v0", "LangGrasp-Cluttered-v0")
    """Env ids to time (e.g. the -v1 ids, whose packed layout rejects fewer layouts)."""
    interleave: bool = True
    """Pools take turns episode by episode (their processes alive side by side, one running
    at a time); off: one pool's process after another's, as before."""


def measure(
    pool: int,
    episodes: int,
    per_episode: bool | None,
    envs: tuple[str, ...] = ("LangGrasp-Single-v0", "LangGrasp-Cluttered-v0"),
) -> dict:
    """Mean and median reset and step seconds (wall and process CPU) on the cached pass,
    mean physics steps, and the process's peak RSS (one pool, in this process)."""
    import policies
    from benchmarks.episode_timing import resident_mb
    from lgrasp_env.objects.object_set import load_object_set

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
            env = make_env(env_id, objects, per_episode)
            seeds = [episodes, *range(episodes)] if timed else range(episodes + 1)
            times = []
            phases: dict[str, float] = {}
            with phase_cpu(phases) if timed else contextlib.nullcontext():
                times = [timed_episode(env, oracle, seed) for seed in seeds]
            if timed:  # one env's memory: the earlier envs of this process are freed below
                env_rss_mb = max(env_rss_mb, resident_mb())
            close_env(env)
        # The pools draw other objects for the same seeds, which settle for other lengths:
        # the physics step counts say how much of a difference is the scenes'. Seed
        # ``episodes`` ran first in the timed pass too: its phases are in the totals.
        result[env_id] = summarize(times[1:], phases, episodes + 1)
    result["env_rss_mb"] = round(env_rss_mb)
    result["max_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    import mujoco

    # Decoded meshes and textures MuJoCo keeps for recompiles (process-wide, capped).
    result["asset_cache_mb"] = round(mujoco.mj_getCacheSize(mujoco.mj_getCache()) / 2**20)
    return result


Run = tuple[int, bool | None]  # (pool size, per_episode: False = one shared model)


def interleave_order(runs: int, seed_index: int) -> list[int]:
    """Which run goes when for one seed: forwards on even seeds, backwards on odd ones, so a
    steady drift of the machine's speed averages out over each pair of seeds."""
    order = list(range(runs))
    return order if seed_index % 2 == 0 else order[::-1]


def interleaved(runs: list[Run], episodes: int, envs: tuple[str, ...]) -> list[dict]:
    """``measure``'s result for every run, each in its own spawned process, the timed
    episodes taken in turn (``interleave_order``). The untimed first passes of all runs go
    side by side."""
    from tqdm import tqdm

    context = multiprocessing.get_context("spawn")  # threads exist (tqdm, torch): no fork
    workers = []
    for pool, per_episode in runs:
        parent, child = context.Pipe()
        process = context.Process(target=serve, args=(child, pool, per_episode, episodes))
        process.start()
        child.close()  # so a process that dies unanswered is an EOFError here, not a hang
        workers.append((parent, process))

    def answer(index: int):
        pool, per_episode = runs[index]
        try:
            kind, payload = workers[index][0].recv()
        except EOFError:
            kind, payload = "error", f"its process ended (exit code {workers[index][1].exitcode})"
        if kind == "error":
            raise RuntimeError(f"pool {pool} (per_episode={per_episode}) failed:\n{payload}")
        return payload

    def ask(index: int, command: str, value=None):
        workers[index][0].send((command, value))
        return answer(index)

    results: list[dict] = [{"pool": p, "compile_per_episode": m} for p, m in runs]
    env_rss = [0.0] * len(runs)
    try:
        for env_id in envs:
            for connection, _ in workers:
                connection.send(("prepare", env_id))
            for index in range(len(runs)):
                answer(index)
            times: list[list] = [[] for _ in runs]
            for seed in tqdm(range(episodes), desc=f"{env_id} (interleaved)", file=sys.stderr):
                for index in interleave_order(len(runs), seed):
                    times[index].append(ask(index, "episode", seed))
            for index in range(len(runs)):
                finished = ask(index, "finish")
                results[index][env_id] = summarize(times[index], finished["phases"], episodes + 1)
                env_rss[index] = max(env_rss[index], finished["env_rss_mb"])
        for index in range(len(runs)):
            stopped = ask(index, "stop")
            results[index]["env_rss_mb"] = round(env_rss[index])
            results[index]["max_rss_mb"] = round(stopped["max_rss_mb"])
            results[index]["asset_cache_mb"] = round(stopped["asset_cache_mb"])
    except BaseException:
        for _, process in workers:  # the others wait for a command that will not come
            process.kill()
        raise
    finally:
        for _, process in workers:
            process.join(timeout=30)
            if process.is_alive():
                process.kill()
    return results


def ratio_table(results: list[dict], envs: tuple[str, ...]) -> str:
    """Markdown: each per-episode pool's mean reset, step and episode wall seconds divided by
    the smallest per-episode pool's, then the same against the shared model."""
    per_episode = [r for r in results if r["compile_per_episode"] is not False]
    shared = [r for r in results if r["compile_per_episode"] is False]
    base = min(per_episode, key=lambda r: r["pool"])
    lines = [
        "| pool | against | " + " | ".join(f"{e} reset / step / episode" for e in envs) + " |",
        "|---|---|" + "---|" * len(envs),
    ]
    for label, reference in [("per episode", base)] + [("shared model", r) for r in shared]:
        for result in per_episode:
            if result is reference:
                continue
            cells = []
            for env_id in envs:
                mine, theirs = result[env_id], reference[env_id]
                episode = (mine["reset_s"] + mine["step_s"]) / (
                    theirs["reset_s"] + theirs["step_s"]
                )
                cells.append(
                    f"{mine['reset_s'] / theirs['reset_s']:.2f} / "
                    f"{mine['step_s'] / theirs['step_s']:.2f} / {episode:.2f}"
                )
            name = f"{reference['pool']} pool, {label}"
            lines.append(f"| {result['pool']} | {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def check_args(args: TimingArgs) -> None:
    """Refuse a configuration that cannot run, before any process starts."""
    from lgrasp_env.cli_errors import ConfigError

    if not args.pools or min(args.pools) < 1:
        raise ConfigError(f"--pools: every pool size must be >= 1, got {list(args.pools)}")
    if args.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {args.episodes}")
    if not args.envs:
        raise ConfigError("--envs: name at least one env id (e.g. LangGrasp-Single-v1)")


def main(args: TimingArgs) -> None:
    check_args(args)
    # The smallest pool once as one shared model (today's path for small sets), then every
    # pool compiled per episode (the default for a set that builds at first use).
    runs: list[Run] = [(min(args.pools), False)] + [(p, None) for p in args.pools]
    if args.interleave:
        results = interleaved(runs, args.episodes, args.envs)
    else:
        results = []
        for pool, mode in runs:
            code = (
                "import json, benchmarks.procedural_timing as t; "
                f"print(json.dumps(t.measure({pool}, {args.episodes}, {mode}, {args.envs!r})))"
            )
            out = subprocess.run(
                [sys.executable, "-c", code], capture_output=True, text=True, check=True
            )
            results.append(json.loads(out.stdout.strip().splitlines()[-1]))
    for result in results:
        print(json.dumps(result), flush=True)
    print()
    print(ratio_table(results, args.envs))


if __name__ == "__main__":
    import tyro

    from lgrasp_env.cli_errors import exit_on_config_error

    prog = "python -m benchmarks.procedural_timing"
    with exit_on_config_error(prog):
        main(tyro.cli(TimingArgs, prog=prog))
