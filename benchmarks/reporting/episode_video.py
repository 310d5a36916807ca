"""mp4 videos of selected episodes: what the policy saw and chose, and what the robot did.

Episodes are pure functions of their seed, so a video is made after the run by resetting an
env (``render_mode="rgb_array_list"``) with the episode's seed and replaying the recorded
action. Each frame (960×536) has a caption band with the instruction and the outcome, the
policy's observation with its predicted rectangle on the left (480×480, green on success, red
on failure) and the third-person view of the executed motion on the right (480×480, 25 fps);
the last frame is held for a second so the outcome can be read.
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.reporting.episode_snapshot import (
    _slug,
    annotate,
    env_for_record,
    select_records,
)

PANEL = 480
CAPTION_H = 56
FPS = 25
HOLD_S = 1.0
NO_MOTION = ("invalid_grasp", "policy_error", "env_error")  # nothing moved: a still video


def _font(size: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def _outcome(record: dict[str, Any]) -> str:
    return "success" if record.get("success") else f"failed: {record.get('failure_reason')}"


def compose(observation: Any, view: np.ndarray | None, record: dict[str, Any]) -> np.ndarray:
    """One video frame: caption band over [observation panel | third-person view]."""
    from PIL import Image, ImageDraw

    frame = Image.new("RGB", (2 * PANEL, CAPTION_H + PANEL), (0, 0, 0))
    frame.paste(observation, (0, CAPTION_H))
    if view is not None:
        frame.paste(Image.fromarray(view).resize((PANEL, PANEL)), (PANEL, CAPTION_H))
    draw = ImageDraw.Draw(frame)
    colour = (60, 230, 60) if record.get("success") else (240, 70, 70)
    draw.text((8, 4), f'"{str(record.get("instruction", ""))[:90]}"', fill="white", font=_font(20))
    draw.text(
        (8, 30),
        f"{record['policy']}  |  {record['env_id']}  seed {record['seed']}  |  {_outcome(record)}",
        fill=colour,
        font=_font(17),
    )
    return np.asarray(frame)


# Browsers play H.264 only in 4:2:0; the index (moov atom) first lets them start at once.
BROWSER_FFMPEG_PARAMS = ["-pix_fmt", "yuv420p", "-movflags", "+faststart"]


def write_mp4(path: Path, frames: Sequence[np.ndarray], fps: int = FPS) -> None:
    """H.264 (yuv420p) mp4 through imageio-ffmpeg, or moviepy when that is what is installed."""
    if importlib.util.find_spec("imageio_ffmpeg") is not None:
        import imageio.v2 as imageio

        with imageio.get_writer(
            path,
            fps=fps,
            codec="libx264",
            quality=7,
            macro_block_size=8,
            pixelformat="yuv420p",
            output_params=BROWSER_FFMPEG_PARAMS[2:],
        ) as writer:  # type: ignore[call-arg]
            for frame in frames:
                writer.append_data(frame)
        return
    from moviepy import ImageSequenceClip

    ImageSequenceClip(list(frames), fps=fps).write_videofile(
        str(path), codec="libx264", audio=False, logger=None, ffmpeg_params=BROWSER_FFMPEG_PARAMS
    )


def replay_frames(
    env: Any, record: dict[str, Any]
) -> tuple[list[np.ndarray], dict[str, Any] | None]:
    """Reset ``env`` with the record's seed, replay its action; the composed frames and the
    step's info (None when nothing moved), so a caller can check the replay's outcome."""
    obs, _ = env.reset(seed=int(record["seed"]))
    observation = annotate(np.asarray(obs["rgb"]), record, banner=False).resize((PANEL, PANEL))
    action = record.get("action")
    views: list[np.ndarray] = []
    info = None
    if action is not None and record.get("failure_reason") not in NO_MOTION:
        info = env.step(np.asarray(action, dtype=np.float32))[4]
        views = list(env.render() or [])
    if not views:
        views = list(env.render() or [])  # the scene before any motion
    frames = [compose(observation, view, record) for view in views]
    return frames + [frames[-1]] * int(HOLD_S * FPS), info


def episode_frames(env: Any, record: dict[str, Any]) -> list[np.ndarray]:
    """Reset ``env`` with the record's seed, replay its action, return the composed frames."""
    return replay_frames(env, record)[0]


def save_videos(
    out_dir: Path, records: Sequence[dict[str, Any]], per_cell: int, quiet: bool = False
) -> list[Path]:
    """Write ``OUT_DIR/<env>__<policy>__<seed>.mp4`` for the first ``per_cell`` episodes of
    every (env, policy) cell, with a progress bar."""
    from tqdm import tqdm

    import lgrasp_env  # noqa: F401

    out_dir.mkdir(parents=True, exist_ok=True)
    chosen = select_records(records, per_cell)
    envs: dict[tuple[str, str, str], Any] = {}
    written = []
    for record in tqdm(chosen, desc="videos", unit="video", disable=quiet, file=sys.stderr):
        env = env_for_record(envs, record, "rgb_array_list")
        path = out_dir / (
            f"{_slug(record['env_id'])}__{_slug(record['policy'])}__{record['seed']}.mp4"
        )
        write_mp4(path, episode_frames(env, record))
        written.append(path)
    for env in envs.values():
        env.close()
    return written
