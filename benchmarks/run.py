"""The benchmark: every policy on every env over the same seeded episodes, with statistics.

    python -m benchmarks.run                      # quick protocol: every policy, 30 episodes
    python -m benchmarks.run --policies oracle random --episodes 100 --seed 0 --out runs/main

The plan (policies, episodes, workers, output folder) is printed before any episode runs; a
configuration that cannot run (unknown set, split, policy, env, bad count, missing data) stops
there with one line and exit status 2. Episode ``i`` of each (env, policy) cell uses seed
``seed + i``, so all policies face the same scenes and instructions (a paired design).
Records go to ``OUT/episodes.jsonl`` one by one;
rerunning the same command with the same ``--out`` resumes where it stopped, even after
``kill -9`` (without ``--out`` the folder is derived from the set, split, seed, policies and
envs, so the same command finds it again). At the end ``OUT/summary.md`` (table with Wilson
intervals, failure reasons, policy time, exact McNemar tests against ``--reference``,
breakdowns by expression type, object, category and clutter), ``OUT/episodes.csv``,
``OUT/breakdowns.csv``, ``OUT/run.json`` (versions, git commit, object manifest hash, machine,
and the history of every command run into the folder), ``OUT/success.png`` and
``OUT/report.html`` (every table, the chart and a gallery of re-simulated episodes with videos
in ``OUT/report_media/``) are written.

Evaluation variants (``benchmarks.running.episode_variants``; a table each in summary.md):
``--prompt-swap`` (grounding test), ``--attempts K``, ``--verdict shake``, ``--randomize``.
"""

from __future__ import annotations

import dataclasses
import importlib
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import tyro

from benchmarks.running.episode_runner import EpisodeTask
from benchmarks.running.parallel import Backend
from benchmarks.running.supervised_runner import DEFAULT_POLICY_TIMEOUT_S
from lgrasp_env.cli_errors import TRACEBACK_VAR, ConfigError, exit_on_config_error
from lgrasp_env.exceptions import LGraspError, UnknownNameError

DEFAULT_ENVS = ("LangGrasp-Single-v0", "LangGrasp-Cluttered-v0")


@dataclass(frozen=True)
class RunConfig:
    """Benchmark grasp policies on the LangGrasp envs over the same seeded episodes.

    The default is the quick protocol (30 episodes per env and policy, every core, a few
    minutes); --episodes 100 is the full one. Prints its plan and output folder first;
    rerunning the same command resumes into the same folder."""

    policies: Annotated[tuple[str, ...], tyro.conf.arg(aliases=("--policy",))] = ()
    """Policy specs: registered names (oracle, random, graspmamba, ...), entry-point names,
    path/to/checkpoint.pt (any policies.train checkpoint or export), path/to/file.py:Class,
    package.module:Class or tcp://HOST:PORT (a policy server).
    Empty: every registered policy that loads."""
    envs: tuple[str, ...] = DEFAULT_ENVS
    """Env ids, one table column each."""
    object_set: str = "primitives"
    """Object set: primitives (built in), scanned or procedural (generated, built at first use)."""
    object_split: str = "all"
    """Objects to draw from: seen, unseen or all."""
    episodes: int = 30
    """Episodes per (env, policy) cell: 30 is the quick protocol, 100 the full one."""
    seed: int = 0
    """Base seed: episode i uses seed + i in every cell."""
    out: Path | None = None
    """Output folder (default runs/<set>-<split>-seed<seed>-<hash of policies and envs>, so
    the same command resumes into the same folder)."""
    workers: int = 0
    """Parallel workers, one env each (0: one per CPU core)."""
    backend: Backend = "process"
    """process: a local spawn pool; ray: Ray actors (local with num_cpus=workers, or --ray-address)."""
    ray_address: str | None = None
    """Address of a running Ray cluster (backend ray only)."""
    reference: str | None = None
    """Policy the paired (McNemar) tests compare the others with (default: per env, the best
    policy that is not privileged, i.e. not the oracle)."""
    videos: int = 0
    """Write an mp4 of the executed grasp (observation with the predicted rectangle, the
    robot's motion, instruction and outcome) for the first N episodes of each cell, under
    OUT/videos/."""
    verify: int = 4
    """After the run, re-run this many finished episodes in fresh envs and check that they
    match their records (evidence of no dependence on episode history; 0: skip)."""
    gallery: int = 1
    """Episodes per (policy, outcome) that OUT/report.html shows, re-simulated after the run
    with a video each under OUT/report_media/ (about 13 s per video on 2 cores, shared among
    --workers local processes; videos already there are reused)."""
    no_gallery: bool = False
    """Write report.html without the episode gallery (no re-simulation)."""
    quiet: bool = False
    """No plan and no progress bar."""
    policy_timeout: float | None = DEFAULT_POLICY_TIMEOUT_S
    """Seconds a policy may take for one episode (loading it in a fresh worker, reset, act)
    before that episode is recorded as policy_timeout and its worker restarted; None: no
    limit."""
    prompt_swap: bool = False
    """Grounding test: every Cluttered episode also runs on the same scene with the
    instruction naming another object (variant prompt_swap); summary.md gets the grounding
    score per policy."""
    attempts: int = 1
    """Grasps a policy may try per episode (1-10); after a failed one it gets the new
    observation. summary.md shows first-attempt and within-K success side by side."""
    verdict: Literal["standard", "shake"] = "standard"
    """standard: the -v0 verdict; shake: a grasp that passes is then shaken (lateral and
    twist, see the env docstring) and fails as slipped if it drops the object."""
    randomize: bool = False
    """Robustness track: every episode also runs on the same scene under randomised lights,
    table appearance and camera jitter (variant randomized); summary.md gets the drop."""


@dataclass(frozen=True)
class RunPlan:
    """A checked configuration: the policies that load (and which are privileged), those
    skipped and why, and the output folder."""

    config: RunConfig
    labels: list[str]
    skipped: dict[str, str]
    privileged: tuple[str, ...]
    out: Path
    policy_files: dict[str, dict[str, str]] = dataclasses.field(default_factory=dict)
    """The file behind each label and its sha256 (``running.policy_files``)."""


def resolve_policies(
    requested: tuple[str, ...],
) -> tuple[list[str], dict[str, str], tuple[str, ...]]:
    """Check that each policy loads here; with none requested take every registered one that
    loads. Returns the labels, why defaults were skipped, and the privileged labels (those
    that read ground truth, like the oracle)."""
    import policies
    from benchmarks.running.policy_loading import load_policy

    explicit = bool(requested)
    names = list(requested) if explicit else list(policies.default_policies())
    kept, skipped, privileged = [], {}, []
    for name in names:
        try:
            policy = load_policy(name)
        except Exception as error:
            if explicit and isinstance(error, LGraspError):
                raise  # already names the problem and the choices
            if explicit:
                raise ConfigError(
                    f"policy {name!r} failed to load: {type(error).__name__}: {error} "
                    f"(set {TRACEBACK_VAR}=1 for the traceback)"
                ) from error
            skipped[name] = f"{type(error).__name__}: {error}"
            continue
        if getattr(policy, "privileged", False):
            privileged.append(name)
        closer = getattr(policy, "close", None)
        if callable(closer):
            closer()
        kept.append(name)
    if len(set(kept)) != len(kept):
        raise ConfigError(f"--policies repeats a spec: {kept}")
    return kept, skipped, tuple(privileged)


def absolute_spec(spec: str) -> str:
    """``rel/file.py:Class`` → ``/abs/rel/file.py:Class`` and ``rel/x.pt`` → ``/abs/rel/x.pt``,
    so workers anywhere can load it."""
    if spec.endswith(".pt") and "://" not in spec:
        return str(Path(spec).resolve())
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
            try:
                importlib.import_module(module)
            except ImportError as error:
                raise ConfigError(f"--envs {env_id}: cannot import {module!r}: {error}") from error
        if bare_id not in gym.registry:
            valid = sorted(k for k in gym.registry if k.startswith("LangGrasp"))
            raise UnknownNameError("env id (--envs)", env_id, valid)


def make_tasks(config: RunConfig, policy_labels: list[str]) -> list[EpisodeTask]:
    """Seed-major order, so a partial run covers every cell about equally. Every episode
    runs nominal; --prompt-swap adds its swap partner (Cluttered envs), --randomize its
    randomised twin; --attempts and --verdict apply to all of them."""
    from benchmarks.running.episode_variants import NOMINAL, PROMPT_SWAP, RANDOMIZED, is_cluttered

    variants = {
        env_id: [NOMINAL]
        + ([PROMPT_SWAP] if config.prompt_swap and is_cluttered(env_id) else [])
        + ([RANDOMIZED] if config.randomize else [])
        for env_id in config.envs
    }
    return [
        EpisodeTask(
            env_id,
            config.object_set,
            config.object_split,
            policy,
            config.seed + i,
            variant,
            config.attempts,
            config.verdict,
        )  # fmt: skip
        for i in range(config.episodes)
        for env_id in config.envs
        for policy in policy_labels
        for variant in variants[env_id]
    ]


def prepare(config: RunConfig) -> RunPlan:
    """Check everything that can be checked before any work (raises ``LGraspError``s that
    name the field and the valid choices); writes nothing."""
    from benchmarks.running import policy_files, run_plan

    run_plan.check_counts(config)
    run_plan.check_objects(config.object_set, config.object_split)
    check_envs(config.envs)
    labels, skipped, privileged = resolve_policies(config.policies)
    if not labels:
        raise ConfigError(f"no policy could be loaded: {skipped}")
    run_plan.check_reference(config.reference, labels)
    out = config.out or run_plan.default_out(config)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} exists and is not a folder")
    files = policy_files.policy_files(labels)
    if out.is_dir():
        policy_files.check_unchanged(out, files)
    return RunPlan(config, labels, skipped, privileged, out, files)


def run(config: RunConfig) -> Path:
    """Run (or resume) the benchmark described by ``config``; returns the output folder."""
    return execute(prepare(config))


def execute(plan: RunPlan) -> Path:
    """Run the checked plan: episodes, then the report."""
    from tqdm import tqdm

    from benchmarks.reporting.run_report import run_notes, run_title, write_run_report
    from benchmarks.running import policy_files, run_plan
    from benchmarks.running.parallel import run_tasks
    from benchmarks.running.reproducibility_check import pick_tasks, replay
    from benchmarks.running.results_store import ResultsStore
    from benchmarks.running.run_header import build_header

    config, labels, out = plan.config, plan.labels, plan.out
    store = ResultsStore(out)
    tasks = make_tasks(config, labels)
    todo = [t for t in tasks if t.key not in store]
    done_before = len(tasks) - len(todo)
    workers = run_plan.cpu_workers(config.workers, len(todo))
    announcement = run_plan.announce(
        config, labels, plan.skipped, out, len(tasks), done_before, workers,
        " (dropped a torn last line)" if store.dropped_partial_line else "",
    )  # fmt: skip
    if config.quiet:  # the resume line stays: scripts read it
        announcement = "\n".join(line for line in announcement.splitlines() if "resuming" in line)
    if announcement:
        print(announcement, file=sys.stderr, flush=True)

    config_dict = {
        k: str(v) if isinstance(v, Path) else v for k, v in dataclasses.asdict(config).items()
    }
    header = build_header(
        {**config_dict, "policies": labels, "out": str(out), "workers": workers},
        [(config.object_set, config.object_split)],
    )
    entry = run_plan.history_entry(header, done_before)
    header.update(
        skipped_policies=plan.skipped,
        privileged_policies=list(plan.privileged),
        # Earlier invocations' labels stay, so a later resume of them is still checked.
        policy_files={**policy_files.recorded_policy_files(out / "run.json"), **plan.policy_files},
        episodes_done_at_start=done_before,
        started_utc=entry["started_utc"],
        history=[*run_plan.previous_history(out / "run.json"), entry],
    )
    run_plan.write_header(out / "run.json", header)  # an interrupted run keeps its entry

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
            workers,
            config.backend,
            ray_address=config.ray_address,
            policy_specs=specs,
            policy_timeout=config.policy_timeout,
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
    checks = pick_tasks(tasks, config.verify)
    if checks and not config.quiet:
        print(f"re-running {len(checks)} episodes in fresh envs to check them", file=sys.stderr)
    verified = replay(checks, by_key, specs, config.policy_timeout)

    title = run_title(config.object_set, config.object_split, config.episodes, config.seed)
    notes = run_notes(
        {**header, "wall_s": wall_s, "episodes_run": len(todo), "reproducibility": verified}
    )
    summary = write_run_report(
        out, records, labels, list(config.envs), title, notes, config.reference,
        plan.privileged, 0 if config.no_gallery else config.gallery, config.quiet,
        run_plan.cpu_workers(config.workers, len(tasks)),  # the gallery's local processes
    )  # fmt: skip
    videos: list[Path] = []
    if config.videos > 0:
        from benchmarks.reporting.episode_video import save_videos

        # A video replays the record's seed and action: the nominal episodes.
        nominal = [r for r in records if r.get("variant", "nominal") == "nominal"]
        videos = save_videos(out / "videos", nominal, config.videos, quiet=config.quiet)
    finished = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    entry.update(finished_utc=finished, episodes_run=len(todo), wall_s=wall_s)
    header.update(
        wall_s=wall_s,
        episodes_run=len(todo),
        reproducibility=verified,
        videos=[str(v) for v in videos],
        finished_utc=finished,
    )
    run_plan.write_header(out / "run.json", header)
    print(summary)
    print(f"results in {out}", file=sys.stderr)
    return out


def _key(record: dict[str, Any]) -> tuple[str, str, str, str, int, str, int, str]:
    from benchmarks.running.results_store import record_key

    return record_key(record)


PROG = "python -m benchmarks.run"


def main() -> None:
    config = tyro.cli(RunConfig, prog=PROG)
    with exit_on_config_error(PROG):
        plan = prepare(config)
    execute(plan)


if __name__ == "__main__":
    main()
