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

import json
import multiprocessing
import subprocess
import sys
from dataclasses import dataclass

from benchmarks.env_checks.pool_episodes import PoolEpisodes, serve, summarize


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
    """One pool in this process (``PoolEpisodes``): per env id the means and medians of the
    timed pass's reset and step seconds (wall and process CPU), its physics steps and reset
    phases; the largest env RSS, the process's peak and the asset cache."""
    timing = PoolEpisodes(pool, per_episode, episodes)
    result: dict = {"pool": pool, "compile_per_episode": per_episode}
    env_rss_mb = 0.0
    for env_id in envs:
        timing.prepare(env_id)
        times = [timing.episode(seed) for seed in range(episodes)]
        finished = timing.finish()
        result[env_id] = summarize(times, finished["phases"], episodes + 1)
        env_rss_mb = max(env_rss_mb, finished["env_rss_mb"])
    return result | rounded_memory(env_rss_mb, timing.process_summary())


def rounded_memory(env_rss_mb: float, process: dict[str, float]) -> dict[str, int]:
    return {
        "env_rss_mb": round(env_rss_mb),
        "max_rss_mb": round(process["max_rss_mb"]),
        "asset_cache_mb": round(process["asset_cache_mb"]),
    }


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
            results[index] |= rounded_memory(env_rss[index], ask(index, "stop"))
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
