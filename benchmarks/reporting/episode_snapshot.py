"""Annotated pictures of selected episodes: the instruction and the predicted rectangle.

Episodes are pure functions of their seed, so a snapshot is made after the run by resetting
a fresh env with the episode's seed and replaying the recorded action: the left panel is the
policy's observation with its rectangle (green on success, red on failure) and the
instruction, the right panel the env's third-person ``rgb_array`` view after the grasp.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")[:60]


def select_records(records: Sequence[dict[str, Any]], per_cell: int) -> list[dict[str, Any]]:
    """The first ``per_cell`` seeds of every (env, policy) cell."""
    chosen: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for record in sorted(records, key=lambda r: int(r["seed"])):
        cell = chosen.setdefault((record["env_id"], record["policy"]), [])
        if len(cell) < per_cell:
            cell.append(record)
    return [r for cell in chosen.values() for r in cell]


def annotate(rgb: np.ndarray, record: dict[str, Any], banner: bool = True) -> Any:
    """The observation with the predicted rectangle and (``banner``) the instruction drawn
    on it."""
    from PIL import Image, ImageDraw

    from lgrasp_env.grasp import Grasp

    scale = max(1, 448 // max(rgb.shape[:2]))  # small observations are upscaled to read
    image = Image.fromarray(rgb).resize((rgb.shape[1] * scale, rgb.shape[0] * scale))
    draw = ImageDraw.Draw(image)
    action = record.get("action")
    colour = (40, 220, 40) if record.get("success") else (230, 40, 40)
    if action is not None and all(isinstance(v, float | int) for v in action):
        corners = Grasp.from_action(action).corners() * scale
        points = [tuple(p) for p in corners]
        draw.line([*points, points[0]], fill=colour, width=3)
        # The jaws: the two edges across the closing axis.
        draw.line([points[0], points[3]], fill=(255, 255, 0), width=3)
        draw.line([points[1], points[2]], fill=(255, 255, 0), width=3)
    if not banner:
        return image
    outcome = "success" if record.get("success") else str(record.get("failure_reason"))
    draw.rectangle([0, 0, image.width, 30], fill=(0, 0, 0))
    draw.text((4, 2), str(record.get("instruction", ""))[:80], fill="white")
    draw.text((4, 16), f"{record['policy']} seed {record['seed']}: {outcome}", fill=colour)
    return image


def env_for_record(envs: dict[tuple[str, str, str], Any], record: dict[str, Any], render_mode: str):
    """The env that replays ``record``: one per (env id, object set, split), made at first need
    and kept in ``envs`` (the caller closes them)."""
    import gymnasium as gym

    import lgrasp_env  # noqa: F401  (registers the env ids)

    key = (record["env_id"], record["object_set"], record["object_split"])
    if key not in envs:
        envs[key] = gym.make(
            key[0], object_set=key[1], object_split=key[2], render_mode=render_mode
        )
    return envs[key]


def save_snapshots(out_dir: Path, records: Sequence[dict[str, Any]], per_cell: int) -> list[Path]:
    """Write ``OUT_DIR/<env>__<policy>__<seed>.png`` for the selected episodes."""
    from PIL import Image

    import lgrasp_env  # noqa: F401

    out_dir.mkdir(parents=True, exist_ok=True)
    envs: dict[tuple[str, str, str], Any] = {}
    written = []
    for record in select_records(records, per_cell):
        env = env_for_record(envs, record, "rgb_array")
        obs, _ = env.reset(seed=int(record["seed"]))
        panels = [annotate(np.asarray(obs["rgb"]), record)]
        action = record.get("action")
        if action is not None and record.get("failure_reason") not in ("invalid_grasp",):
            try:
                env.step(np.asarray(action, dtype=np.float32))
                frame = env.render()
                if frame is not None:
                    view = Image.fromarray(np.asarray(frame))
                    panels.append(view.resize((panels[0].height * view.width // view.height,
                                               panels[0].height)))  # fmt: skip
            except Exception:  # noqa: BLE001  (a snapshot is a courtesy, never a failure)
                pass
        canvas = Image.new("RGB", (sum(p.width for p in panels), panels[0].height))
        x = 0
        for panel in panels:
            canvas.paste(panel, (x, 0))
            x += panel.width
        name = f"{_slug(record['env_id'])}__{_slug(record['policy'])}__{record['seed']}.png"
        canvas.save(out_dir / name)
        written.append(out_dir / name)
    for env in envs.values():
        env.close()
    return written
