"""What each render mode costs: ``env.step`` wall time with the oracle on the same seeds.

    python -m benchmarks.render_cost --episodes 5

``rgb_array`` renders only when ``render()`` is called, so its step should cost what
``render_mode=None`` costs; ``rgb_array_list`` renders the motion (25 fps) during the step
and says how long in ``info["timings"]["render"]``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import tyro

MODES = (None, "rgb_array", "rgb_array_list")


@dataclass(frozen=True)
class RenderCostConfig:
    """Time env.step per render mode on the same seeds (oracle grasps)."""

    env_id: str = "LangGrasp-Single-v0"
    """Env to time."""
    episodes: int = 5
    """Seeds 0..episodes-1, the same for every mode (rgb_array_list renders ~100 frames each)."""


def time_steps(env_id: str, seeds: range) -> dict[str | None, dict[str, float]]:
    """Median step, render-in-step and render() seconds per mode over ``seeds``; the modes
    take turns on each seed, so a busy machine slows them alike."""
    import statistics

    import gymnasium as gym

    import lgrasp_env  # noqa: F401
    from policies.oracle_policy import OraclePolicy

    envs = {mode: gym.make(env_id, render_mode=mode) for mode in MODES}
    policy = OraclePolicy()
    samples: dict[str | None, dict[str, list[float]]] = {
        mode: {"step_s": [], "render_in_step_s": [], "render_call_s": []} for mode in MODES
    }
    for env in envs.values():
        env.reset(seed=seeds[0])  # builds renderer and executor outside the timing
    for seed in seeds:
        for mode, env in envs.items():
            obs, _ = env.reset(seed=seed)
            policy.reset(env)
            action = policy.act(obs)
            start = time.perf_counter()
            _, _, _, _, info = env.step(action)
            samples[mode]["step_s"].append(time.perf_counter() - start)
            samples[mode]["render_in_step_s"].append(info["timings"]["render"])
            start = time.perf_counter()
            env.render()
            samples[mode]["render_call_s"].append(time.perf_counter() - start)
    for env in envs.values():
        env.close()
    return {
        mode: {k: statistics.median(v) for k, v in columns.items()}
        for mode, columns in samples.items()
    }


def main() -> None:
    config = tyro.cli(RenderCostConfig, prog="python -m benchmarks.render_cost")
    results = time_steps(config.env_id, range(config.episodes))
    base = results[None]["step_s"]
    print(
        "| render_mode | seeds | step (s, median) | of which render (s) | render() (s) | vs None |"
    )
    print("|---|---|---|---|---|---|")
    for mode, r in results.items():
        print(
            f"| {mode} | 0-{config.episodes - 1} | {r['step_s']:.2f} | {r['render_in_step_s']:.2f} "
            f"| {r['render_call_s']:.3f} | {r['step_s'] / base:.2f}x |"
        )


if __name__ == "__main__":
    main()
