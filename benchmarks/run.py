"""The benchmark: every policy on every env over the same seeded episodes, with statistics.

    python -m benchmarks.run --policies oracle random --episodes 100 --seed 0 --out runs/main

Episode ``i`` of each (env, policy) cell uses seed ``seed + i``, so all policies face the same
scenes and instructions (a paired design). Records go to ``OUT/episodes.jsonl`` one by one;
rerunning the same command with the same ``--out`` resumes where it stopped, even after
``kill -9``. At the end ``OUT/summary.md`` (table with Wilson intervals, failure reasons,
policy time, exact McNemar tests), ``OUT/episodes.csv``, ``OUT/run.json`` (versions, git
commit, object manifest hash, machine, command) and ``OUT/success.png`` are written.
"""

from __future__ import annotations

import dataclasses
import importlib
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import tyro

from benchmarks.episode_runner import EpisodeTask
from benchmarks.parallel import Backend
from lgrasp_env.exceptions import UnknownNameError

DEFAULT_ENVS = ("LangGrasp-Single-v0", "LangGrasp-Cluttered-v0")


@dataclass(frozen=True)
class RunConfig:
    """Benchmark grasp policies on the LangGrasp envs (results resume with the same --out)."""

    policies: Annotated[tuple[str, ...], tyro.conf.arg(aliases=("--policy",))] = ()
    """Policy specs: registered names (oracle, random, graspmamba, ...), entry-point names,
    path/to/file.py:Class, package.module:Class or tcp://HOST:PORT (a policy server).
    Empty: every registered policy that loads."""
    envs: tuple[str, ...] = DEFAULT_ENVS
    """Env ids, one table column each."""
    object_set: str = "primitives"
    """Object set: primitives (built in), scanned or procedural (generated, built at first use)."""
    object_split: str = "all"
    """Objects to draw from: seen, unseen or all."""
    episodes: int = 100
    """Episodes per (env, policy) cell."""
    seed: int = 0
    """Base seed: episode i uses seed + i in every cell."""
    out: Path | None = None
    """Output folder (default runs/<UTC timestamp>); rerun with the same folder to resume."""
    workers: int = 1
    """Parallel workers, one env each."""
    backend: Backend = "process"
    """process: a local spawn pool; ray: Ray actors (local with num_cpus=workers, or --ray-address)."""
    ray_address: str | None = None
    """Address of a running Ray cluster (backend ray only)."""
    videos: int = 0
    """Save an annotated snapshot (instruction + predicted rectangle) of the first N episodes
    of each cell under OUT/videos/."""
    verify: int = 4
    """After the run, re-run this many finished episodes in fresh envs and check that they
    match their records (evidence of no dependence on episode history; 0: skip)."""
    quiet: bool = False
    """No progress bar."""


def resolve_policies(requested: tuple[str, ...]) -> tuple[list[str], dict[str, str]]:
    """Check that each policy loads here; with none requested take every registered one that
    loads. Returns the labels and, for defaults that were skipped, why."""
    import policies
    from benchmarks.policy_loading import load_policy

    explicit = bool(requested)
    names = list(requested) if explicit else list(policies.available_policies())
    kept, skipped = [], {}
    for name in names:
        try:
            policy = load_policy(name)
        except Exception as error:
            if explicit:
                raise
            skipped[name] = f"{type(error).__name__}: {error}"
            continue
        closer = getattr(policy, "close", None)
        if callable(closer):
            closer()
        kept.append(name)
    if len(set(kept)) != len(kept):
        raise ValueError(f"policy specs repeat: {kept}")
    return kept, skipped


def absolute_spec(spec: str) -> str:
    """``rel/file.py:Class`` → ``/abs/rel/file.py:Class``, so workers anywhere can load it."""
    location, sep, attr = spec.rpartition(":")
    if sep and location.endswith(".py") and "://" not in spec:
        return f"{Path(location).resolve()}:{attr}"
    return spec


def check_envs(envs: tuple[str, ...]) -> None:
    import gymnasium as gym

    import lgrasp_env  # noqa: F401

    for env_id in envs:
        # gym.make accepts "module:EnvId" (import module, which registers EnvId); so do we.
        module, _, bare_id = env_id.rpartition(":")
        if module:
            importlib.import_module(module)
        if bare_id not in gym.registry:
            valid = sorted(k for k in gym.registry if k.startswith("LangGrasp"))
            raise UnknownNameError("env id", env_id, valid)


def make_tasks(config: RunConfig, policy_labels: list[str]) -> list[EpisodeTask]:
    """Seed-major order, so a partial run covers every cell about equally."""
    return [
        EpisodeTask(env_id, config.object_set, config.object_split, policy, config.seed + i)
        for i in range(config.episodes)
        for env_id in config.envs
        for policy in policy_labels
    ]


def run(config: RunConfig) -> Path:
    """Run (or resume) the benchmark described by ``config``; returns the output folder."""
    import json

    from tqdm import tqdm

    from benchmarks.parallel import run_tasks
    from benchmarks.report import plot_success, summary_markdown, write_csv
    from benchmarks.reproducibility_check import pick_tasks, replay, summary_lines
    from benchmarks.results_store import ResultsStore
    from benchmarks.run_header import build_header
    from lgrasp_env.objects.object_set import OBJECT_SPLITS

    if config.object_split not in OBJECT_SPLITS:
        raise UnknownNameError("object split", config.object_split, OBJECT_SPLITS)
    if config.episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {config.episodes}")
    check_envs(config.envs)
    labels, skipped = resolve_policies(config.policies)
    if not labels:
        raise RuntimeError(f"no policy could be loaded: {skipped}")
    for name, why in skipped.items():
        print(f"skipping policy {name}: {why}", file=sys.stderr)
    out = config.out or Path("runs") / time.strftime("%Y%m%d-%H%M%S", time.gmtime())

    store = ResultsStore(out)
    tasks = make_tasks(config, labels)
    todo = [t for t in tasks if t.key not in store]
    done_before = len(tasks) - len(todo)
    if done_before:
        note = " (dropped a torn last line)" if store.dropped_partial_line else ""
        print(
            f"resuming {out}: {done_before} of {len(tasks)} episodes already done{note}",
            file=sys.stderr,
        )

    config_dict = {
        k: str(v) if isinstance(v, Path) else v for k, v in dataclasses.asdict(config).items()
    }
    header = build_header(
        {**config_dict, "policies": labels, "out": str(out)},
        [(config.object_set, config.object_split)],
    )
    header.update(
        skipped_policies=skipped,
        episodes_done_at_start=done_before,
        started_utc=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    )

    specs = {label: absolute_spec(label) for label in labels}
    start = time.perf_counter()
    try:
        progress = tqdm(
            total=len(tasks),
            initial=done_before,
            disable=config.quiet,
            desc="episodes",
            unit="ep",
            dynamic_ncols=True,
        )
        for record in run_tasks(
            todo,
            config.workers,
            config.backend,
            ray_address=config.ray_address,
            policy_specs=specs,
        ):
            store.append(record)
            progress.update(1)
        progress.close()
        store.finalize()
    finally:
        store.close()
    wall_s = time.perf_counter() - start

    wanted = {t.key for t in tasks}
    records = [r for r in store.records() if _key(r) in wanted]
    by_key = {_key(r): r for r in records}
    verified = replay(pick_tasks(tasks, config.verify), by_key, specs)
    header.update(
        wall_s=wall_s,
        episodes_run=len(todo),
        reproducibility=verified,
        finished_utc=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    )
    (out / "run.json").write_text(json.dumps(header, indent=2, default=str) + "\n")

    title = (
        f"LangGrasp benchmark: {config.object_set}/{config.object_split} objects, "
        f"{config.episodes} episodes per cell, seeds {config.seed}–{config.seed + config.episodes - 1}"
    )
    commit = (header["git"].get("commit") or "unknown")[:10]
    notes = [
        f"git {commit}{' (dirty)' if header['git'].get('dirty') else ''}, "
        f"objects sha256 {_manifest_digest(header)}, {config.workers} worker(s) "
        f"({config.backend}), wall time {wall_s:.0f} s for {len(todo)} new episodes",
        *summary_lines(verified),
    ]
    summary = summary_markdown(records, labels, list(config.envs), title, notes)
    (out / "summary.md").write_text(summary)
    write_csv(out / "episodes.csv", records)
    plot_success(out / "success.png", records, labels, list(config.envs))
    if config.videos > 0:
        from benchmarks.episode_snapshot import save_snapshots

        save_snapshots(out / "videos", records, config.videos)
    print(summary)
    print(f"results in {out}", file=sys.stderr)
    return out


def _key(record: dict[str, Any]) -> tuple[str, str, str, str, int]:
    from benchmarks.results_store import record_key

    return record_key(record)


def _manifest_digest(header: dict[str, Any]) -> str:
    manifests = header.get("object_manifest") or {}
    digests = [m.get("sha256", "?")[:12] for m in manifests.values()]
    return ", ".join(digests) or "?"


def main() -> None:
    run(tyro.cli(RunConfig))


if __name__ == "__main__":
    main()
