"""Validate seeded resets: no MuJoCo warning, every object at rest on the table in the workspace.

python -m benchmarks.check_resets --resets 200
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import tyro
from tqdm import tqdm


@dataclass(frozen=True)
class Args:
    resets: int = 200
    """Seeded resets per env (seeds 0..resets-1)."""
    envs: tuple[str, ...] = ("LangGrasp-Single-v0", "LangGrasp-Cluttered-v0")
    """Env ids to check."""
    object_set: str = "primitives"
    """Object set."""


def check_scene(env) -> list[str]:
    """Problems with the current scene (empty when it is valid)."""
    unwrapped = env.unwrapped
    data, arena = unwrapped.data, unwrapped.arena
    problems = [f"warning {i}: {w.number}" for i, w in enumerate(data.warning) if w.number]
    cx, cy = arena.workspace_center
    hx, hy = arena.workspace_half_size
    for inst in unwrapped.scene.instances:
        x, y, z = data.xpos[inst.body_id]
        speed = float(np.abs(data.qvel[inst.qvel_address : inst.qvel_address + 6]).max())
        if speed > 5e-3:
            problems.append(f"{inst.model.id} moving ({speed:.4f})")
        if z < 0.0:
            problems.append(f"{inst.model.id} below the table")
        if abs(x - cx) > hx + 0.03 or abs(y - cy) > hy + 0.03:
            problems.append(f"{inst.model.id} outside the workspace")
    return problems


def main(args: Args) -> None:
    import gymnasium as gym

    import lgrasp_env  # noqa: F401

    for env_id in args.envs:
        env = gym.make(env_id, object_set=args.object_set)
        bad, counts = 0, []
        for seed in tqdm(range(args.resets), desc=env_id):
            _, info = env.reset(seed=seed)
            counts.append(len(info["objects"]))
            problems = check_scene(env)
            if problems:
                bad += 1
                print(f"seed {seed}: {problems}")
        print(
            f"{env_id}: {args.resets - bad}/{args.resets} valid resets; objects per scene "
            f"min {min(counts)} mean {np.mean(counts):.2f} max {max(counts)}"
        )
        env.close()


if __name__ == "__main__":
    main(tyro.cli(Args, prog="python -m benchmarks.check_resets"))
