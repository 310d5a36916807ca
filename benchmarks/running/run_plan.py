"""What a benchmark run will do, decided and checked before any episode runs.

``check_counts`` and ``check_names`` reject a configuration that cannot run (one line naming
the field and the valid range or choices); ``default_out`` gives a folder that depends only
on what is measured, so rerunning the same command resumes into it; ``announce`` is the plan
printed before the progress bar; ``history_entry`` / ``write_header`` keep every invocation
of a folder in ``run.json``.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lgrasp_env.cli_errors import ConfigError, require
from lgrasp_env.exceptions import UnknownNameError

FULL_PROTOCOL_EPISODES = 100
# Rough wall time of one episode on one core of a 2-core machine (reset + policy + grasp,
# learned policies included; measured 1.1-2 s): only for the announced estimate.
SECONDS_PER_EPISODE = 1.5
VIDEO_BACKENDS = ("moviepy", "imageio")
MAX_ATTEMPTS = 10  # --attempts: more says nothing a policy's retry behaviour has not shown
VERDICTS = ("standard", "shake")


def check_counts(config: Any) -> None:
    """Counts and seeds: episodes >= 1, workers >= 0, seed >= 0, videos, verify, gallery >= 0."""
    require(config.episodes >= 1, "--episodes", f"must be >= 1 (got {config.episodes})")
    require(
        config.workers >= 0, "--workers", f"must be >= 0, 0 = one per core (got {config.workers})"
    )
    require(config.seed >= 0, "--seed", f"must be >= 0 (got {config.seed})")
    require(config.videos >= 0, "--videos", f"must be >= 0 (got {config.videos})")
    require(config.verify >= 0, "--verify", f"must be >= 0 (got {config.verify})")
    gallery = getattr(config, "gallery", 0)
    require(gallery >= 0, "--gallery", f"must be >= 0, 0 = no gallery (got {gallery})")
    require(
        1 <= config.attempts <= MAX_ATTEMPTS,
        "--attempts",
        f"must be in [1, {MAX_ATTEMPTS}] (got {config.attempts})",
    )
    require(
        config.verdict in VERDICTS,
        "--verdict",
        f"must be one of {', '.join(VERDICTS)} (got {config.verdict!r})",
    )
    if config.prompt_swap and not any(is_cluttered(e) for e in config.envs):
        raise ConfigError("--prompt-swap needs a Cluttered env in --envs (one object: no swap)")
    if config.backend == "ray" and importlib.util.find_spec("ray") is None:
        raise ConfigError("--backend ray needs Ray: pip install 'lgrasp-env[cluster]'")
    if config.ray_address is not None and config.backend != "ray":
        raise ConfigError("--ray-address needs --backend ray")
    if config.videos and not any(importlib.util.find_spec(m) for m in VIDEO_BACKENDS):
        raise ConfigError(
            "--videos needs moviepy or imageio to write mp4: pip install 'lgrasp-env[video]'"
        )


def check_objects(object_set: str, object_split: str) -> None:
    """The object set and split exist and the split holds objects (loads the set, cached)."""
    from lgrasp_env.objects.object_set import OBJECT_SPLITS, load_object_set, object_set_names

    if object_set not in object_set_names():
        raise UnknownNameError("object set (--object-set)", object_set, object_set_names())
    if object_split not in OBJECT_SPLITS:
        raise UnknownNameError("object split (--object-split)", object_split, OBJECT_SPLITS)
    try:
        objects = load_object_set(object_set).select(object_split)
    except ConfigError:
        raise
    except Exception as error:  # noqa: BLE001  (missing data: say which and stop)
        raise ConfigError(
            f"--object-set {object_set}: cannot load it: {type(error).__name__}: {error}"
        ) from error
    if not objects:
        raise ConfigError(f"--object-split {object_split}: set {object_set!r} has no such objects")


def is_cluttered(env_id: str) -> bool:
    from benchmarks.running.episode_variants import is_cluttered as env_is_cluttered

    try:
        return env_is_cluttered(env_id)
    except Exception:  # noqa: BLE001  (an unknown id is check_envs' to report)
        return False


def check_reference(reference: str | None, labels: Sequence[str]) -> None:
    if reference is not None and reference not in labels:
        raise UnknownNameError(
            "reference policy (--reference; one of --policies)", reference, labels
        )


def cpu_workers(requested: int, episodes_todo: int) -> int:
    """``requested`` workers (0: one per core), never more than there are episodes."""
    import os

    wanted = requested or os.cpu_count() or 1
    return max(1, min(wanted, episodes_todo))


def default_out(config: Any) -> Path:
    """``runs/<set>-<split>-seed<seed>-<hash>``: the same command finds the same folder.

    The hash covers the requested policies and envs; the episode count is left out so a run
    with more episodes (the full protocol) reuses the seeds a shorter one finished."""
    identity = json.dumps({"policies": list(config.policies), "envs": list(config.envs)})
    digest = hashlib.sha1(identity.encode()).hexdigest()[:8]
    return Path("runs") / f"{config.object_set}-{config.object_split}-seed{config.seed}-{digest}"


def announce(
    config: Any,
    labels: Sequence[str],
    skipped: dict[str, str],
    out: Path,
    total: int,
    done_before: int,
    workers: int,
    resume_note: str = "",
) -> str:
    """The plan, printed before any episode runs."""
    last_seed = config.seed + config.episodes - 1
    todo = total - done_before
    seconds = math.ceil(todo / workers) * SECONDS_PER_EPISODE
    estimate = f"{seconds / 60:.0f} min" if seconds >= 90 else f"{seconds:.0f} s"
    lines = [
        f"LangGrasp benchmark: {len(labels)} policies x {len(config.envs)} envs x "
        f"{config.episodes} episodes (seeds {config.seed}-{last_seed}) = {total} episodes, "
        f"{config.object_set}/{config.object_split} objects",
        f"  policies: {', '.join(labels)}",
        *(f"  skipped:  {name} ({why.splitlines()[0][:120]})" for name, why in skipped.items()),
        f"  envs:     {', '.join(config.envs)}",
        f"  workers:  {workers} ({config.backend}); roughly {estimate} for {todo} episodes "
        f"(~{SECONDS_PER_EPISODE:g} s per episode per worker, plus start-up)",
    ]
    if config.episodes < FULL_PROTOCOL_EPISODES:
        lines.append(
            f"  protocol: quick ({config.episodes} per cell, wide intervals); the full "
            f"protocol is --episodes {FULL_PROTOCOL_EPISODES}"
        )
    variants = [
        *(["prompt swap (Cluttered)"] if getattr(config, "prompt_swap", False) else []),
        *(["randomised twin"] if getattr(config, "randomize", False) else []),
        *([f"up to {config.attempts} attempts"] if getattr(config, "attempts", 1) > 1 else []),
        *(["shake verdict"] if getattr(config, "verdict", "standard") == "shake" else []),
    ]
    if variants:
        lines.append(f"  variants: nominal + {', '.join(variants)}")
    lines.append(
        f"  output:   {out}/ (summary.md, episodes.jsonl, success.png, run.json, report.html)"
    )
    gallery = 0 if getattr(config, "no_gallery", False) else getattr(config, "gallery", 0)
    if gallery:
        lines.append(
            f"  gallery:  report.html re-simulates {gallery} episode(s) per policy and outcome "
            "after the run, ~13 s per video (--no-gallery skips it)"
        )
    if done_before:
        lines.append(f"resuming {out}: {done_before} of {total} episodes already done{resume_note}")
    return "\n".join(lines)


def _utc_now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def history_entry(header: dict[str, Any], done_before: int) -> dict[str, Any]:
    """One invocation: its command, where and when it ran, and what was done already."""
    return {
        "command": header["command"],
        "cwd": header["cwd"],
        "git_commit": header.get("git", {}).get("commit"),
        "started_utc": _utc_now(),
        "episodes_done_at_start": done_before,
        "finished_utc": None,  # stays None when the invocation was interrupted
    }


def previous_history(run_json: Path) -> list[dict[str, Any]]:
    """The invocations an earlier ``run.json`` recorded (a header from before histories
    existed counts as one invocation)."""
    if not run_json.is_file():
        return []
    try:
        old = json.loads(run_json.read_text())
    except (OSError, json.JSONDecodeError):
        return []
    if isinstance(old.get("history"), list):
        return list(old["history"])
    if "command" in old:
        keys = ("command", "cwd", "started_utc", "finished_utc", "episodes_done_at_start")
        return [{k: old.get(k) for k in keys}]
    return []


def write_header(run_json: Path, header: dict[str, Any]) -> None:
    """Write ``run.json`` atomically (a kill mid-write keeps the previous one)."""
    tmp = run_json.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(header, indent=2, default=str) + "\n")
    tmp.replace(run_json)
