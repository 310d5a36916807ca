"""The report's episode gallery: for each policy, a few episodes per outcome, re-simulated.

Episodes are pure functions of their seed, so the gallery re-runs chosen episodes after the
run (reset with the seed, replay the recorded action, as ``benchmarks.reporting.episode_video`` does):
the observation with the predicted rectangle and the instruction becomes a JPEG embedded in
the page, the executed motion an H.264 mp4 under ``OUT/report_media/`` (observation beside the
480×480 third-person view, caption burned in). A video already there is reused, so rebuilding
a report costs only the resets. Cost: one ``rgb_array_list`` replay per video (about 13 s on
2 CPU cores), at most ``per_outcome`` × outcomes × policies videos, shared among the
run's workers (spawned processes, each keeping its envs across the videos it renders).
"""

from __future__ import annotations

import base64
import importlib.util
import io
import os
import sys
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

MEDIA_DIR = "report_media"
SUCCESS = "success"
# Outcomes where nothing moved, or no action exists: the snapshot says it all.
NO_VIDEO = ("invalid_grasp", "policy_error", "policy_crash", "policy_timeout", "env_error",
            "policy_unavailable")  # fmt: skip


@dataclass(frozen=True)
class GalleryItem:
    """One re-simulated episode as the report shows it."""

    policy: str
    env_id: str
    seed: int
    outcome: str  # "success" or the failure reason
    instruction: str
    snapshot_jpeg: bytes  # the observation with the rectangle and the instruction
    video: str | None  # path relative to the report, or None
    note: str = ""  # why there is no video, if there is none

    @property
    def snapshot_data_uri(self) -> str:
        return "data:image/jpeg;base64," + base64.b64encode(self.snapshot_jpeg).decode("ascii")


def outcome_of(record: dict[str, Any]) -> str:
    return SUCCESS if record.get("success") else str(record.get("failure_reason"))


def replayable(record: dict[str, Any]) -> bool:
    """A nominal single-attempt episode with the standard verdict: replaying its one action in
    a default env reproduces it. Other variants have their own settings; they are left out."""
    return (
        record.get("variant", "nominal") == "nominal"
        and record.get("verdict_mode", "standard") == "standard"
        and int(record.get("attempts", 1) or 1) <= 1
        and bool(record.get("objects"))  # the scene was built
    )


def select_gallery(
    records: Sequence[dict[str, Any]],
    per_outcome: int,
    policies: Sequence[str],
    envs: Sequence[str],
) -> list[dict[str, Any]]:
    """Per policy: successes first, then failure reasons from most to least frequent; per
    outcome the first ``per_outcome`` episodes in (env, seed) order."""
    chosen = []
    env_rank = {e: i for i, e in enumerate(envs)}
    for policy in policies:
        mine = sorted(
            (r for r in records if r["policy"] == policy and replayable(r)),
            key=lambda r: (env_rank.get(r["env_id"], len(env_rank)), int(r["seed"])),
        )
        counts = Counter(outcome_of(r) for r in mine)
        order = sorted(counts, key=lambda o: (o != SUCCESS, -counts[o], o))
        for outcome in order:
            chosen += [r for r in mine if outcome_of(r) == outcome][:per_outcome]
    return chosen


def _jpeg(image: Any) -> bytes:
    buffer = io.BytesIO()
    image.convert("RGB").save(buffer, format="JPEG", quality=85)
    return buffer.getvalue()


def _replay_mismatch(record: dict[str, Any], info: dict[str, Any] | None) -> str:
    """Empty when the replay ended as the record says (the env's own verdict: the runner may
    have relabelled it ``low_confidence``); else what differs, shown under the video."""
    if info is None:
        return ""
    expected = record.get("env_failure_reason", record.get("failure_reason"))
    if bool(info.get("success")) == bool(record.get("success")) and (
        record.get("success") or info.get("failure_reason") == expected
    ):
        return ""
    got = "success" if info.get("success") else info.get("failure_reason")
    return f"the replay ended as {got}, not as recorded: this env differs from the run's"


def _video_name(record: dict[str, Any]) -> str:
    from benchmarks.reporting.episode_snapshot import _slug

    return f"{_slug(record['env_id'])}__{_slug(record['policy'])}__{record['seed']}.mp4"


def render_gallery(
    out: Path,
    records: Sequence[dict[str, Any]],
    per_outcome: int,
    policies: Sequence[str],
    envs: Sequence[str],
    quiet: bool = False,
    workers: int = 1,
) -> list[GalleryItem]:
    """Re-simulate the chosen episodes; videos go to ``out/report_media/``. ``workers`` > 1
    replays them in that many spawned processes: each episode is a pure function of its
    record, so the items (and their order) are the same as with one."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    chosen = select_gallery(records, per_outcome, policies, envs)
    if not chosen:
        return []
    from tqdm import tqdm

    media = out / MEDIA_DIR
    media.mkdir(parents=True, exist_ok=True)
    can_write_mp4 = any(importlib.util.find_spec(m) for m in ("imageio_ffmpeg", "moviepy"))
    # A Ray run's --workers may count a cluster's cores: the replays use this machine's.
    workers = min(workers, len(chosen), os.cpu_count() or 1)
    bar = tqdm(total=len(chosen), desc="gallery", unit="episode", disable=quiet, file=sys.stderr)
    try:
        if workers == 1:
            return _render_serially(chosen, media, can_write_mp4, bar)
        return _render_in_processes(chosen, media, can_write_mp4, bar, workers)
    finally:
        bar.close()


def _render_serially(
    chosen: Sequence[dict[str, Any]], media: Path, can_write_mp4: bool, bar: Any
) -> list[GalleryItem]:
    envs_made: dict[tuple[str, str, str], Any] = {}
    items = []
    try:
        for record in chosen:
            items.append(gallery_item(envs_made, record, media, can_write_mp4))
            bar.update()
    finally:
        _close(envs_made)
    return items


def _render_in_processes(
    chosen: Sequence[dict[str, Any]], media: Path, can_write_mp4: bool, bar: Any, workers: int
) -> list[GalleryItem]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    items: list[GalleryItem | None] = [None] * len(chosen)
    context = multiprocessing.get_context("spawn")  # no inherited MuJoCo/EGL state
    with ProcessPoolExecutor(workers, context, _init_worker) as pool:
        futures = {
            pool.submit(_item_in_worker, record, media, can_write_mp4): i
            for i, record in enumerate(chosen)
        }
        for future in as_completed(futures):
            items[futures[future]] = future.result()
            bar.update()
    return [item for item in items if item is not None]


def gallery_item(
    envs_made: dict[tuple[str, str, str], Any],
    record: dict[str, Any],
    media: Path,
    can_write_mp4: bool,
) -> GalleryItem:
    """One record's snapshot and video (replayed unless its mp4 is already in ``media``)."""
    import numpy as np

    import lgrasp_env  # noqa: F401  (registers the env ids)
    from benchmarks.reporting.episode_snapshot import annotate, env_for_record
    from benchmarks.reporting.episode_video import replay_frames, write_mp4

    env = env_for_record(envs_made, record, "rgb_array_list")
    obs, _ = env.reset(seed=int(record["seed"]))
    snapshot = _jpeg(annotate(np.asarray(obs["rgb"]), record))
    video, note = None, ""
    path = media / _video_name(record)
    if outcome_of(record) in NO_VIDEO or record.get("action") is None:
        note = "nothing moved: no video"
    elif path.exists() and path.stat().st_size > 0:
        video = f"{MEDIA_DIR}/{path.name}"
    elif not can_write_mp4:
        note = "no video: pip install 'lgrasp-env[video]' to write mp4"
    else:
        frames, info = replay_frames(env, record)
        note = _replay_mismatch(record, info)
        partial = path.with_suffix(".partial.mp4")  # never reuse a torn file
        write_mp4(partial, frames)
        partial.replace(path)
        video = f"{MEDIA_DIR}/{path.name}"
    return GalleryItem(record["policy"], record["env_id"], int(record["seed"]),
                       outcome_of(record), str(record.get("instruction", "")), snapshot,
                       video, note)  # fmt: skip


def _close(envs_made: dict[tuple[str, str, str], Any]) -> None:
    for made in envs_made.values():
        made.close()
    envs_made.clear()


_WORKER_ENVS: dict[tuple[str, str, str], Any] = {}  # a gallery worker's envs, kept across items


def _init_worker() -> None:
    from multiprocessing.util import Finalize

    from benchmarks.running.supervised_runner import limit_threads

    limit_threads()
    os.environ.setdefault("MUJOCO_GL", "egl")
    # Pool workers leave through os._exit, past atexit: close the renderers before that.
    Finalize(None, _close, (_WORKER_ENVS,), exitpriority=10)


def _item_in_worker(record: dict[str, Any], media: Path, can_write_mp4: bool) -> GalleryItem:
    return gallery_item(_WORKER_ENVS, record, media, can_write_mp4)
