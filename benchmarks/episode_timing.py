"""Per-episode wall time of the envs next to the raw cost of the same physics and rendering.

    python -m benchmarks.episode_timing --episodes 20

For every episode it times reset (scene sampling, settling, one RGB-D render) and the grasp
step (IK + physics), counts the physics steps both took, then replays that many bare
``mj_step`` calls on a copy of the model and the same number of renders. The ratio
(episode time / raw time) is the executor's and env's overhead; the CPU columns take the
same ratio in process CPU time, which a machine loaded by other jobs distorts far less.
One untimed warm-up episode per env comes first (``--warmup``): the env's one-time start-up
(GL context, uploads) is not an episode's cost.

The replay steps from the episode's end state with no control, which is cheaper physics than
the episode's own (no grasp contacts; 150-160 µs a step against 180-230 µs for scanned
Cluttered). The ``own`` columns divide by the episode's own physics instead: the process CPU
of the accepted layout's settling and of the motion's ``mj_step`` calls as the env reports
them (``info["timings"]["physics_cpu"]``), plus the replayed render's CPU (an env compiling
per episode first uploads the new scene's meshes and textures, which is overhead). Rejected
layouts' settling counts as overhead in both.
"""

from __future__ import annotations

import resource
import time
from dataclasses import dataclass

import numpy as np
import tyro


@dataclass(frozen=True)
class Args:
    episodes: int = 20
    """Episodes per env (seeds 0..episodes-1)."""
    envs: tuple[str, ...] = ("LangGrasp-Single-v0", "LangGrasp-Cluttered-v0")
    """Env ids to time."""
    object_set: str = "primitives"
    """Object set."""
    max_texture_size: int | None = None
    """Cap object textures to this side (px; the env argument); default: as they are."""
    layout: str | None = None
    """The envs' ``layout`` (``sparse``, ``packed``); default: each id's own."""
    warmup: int = 1
    """Untimed episodes first (seeds after the timed ones). An env's first reset creates the
    GL context and uploads every object's textures and meshes: ~4 s of CPU for the scanned
    set, once per env, not per episode. Its cost is printed; 0 times it with the rest."""


def _raw_cost(env, data, physics_steps: int, renders: int) -> tuple[float, float, float, float]:
    """Wall seconds of the bare physics, of the renders, CPU seconds of both, and of the
    renders alone, stepping ``data`` (an MjData of the env's model, made for this replay) from
    the env's state."""
    import mujoco

    unwrapped = env.unwrapped
    model = unwrapped.builder.model
    mujoco.mj_resetData(model, data)
    data.qpos[:] = unwrapped.data.qpos
    cpu_start = time.process_time()
    start = time.perf_counter()
    for _ in range(physics_steps):
        mujoco.mj_step(model, data)
    physics = time.perf_counter() - start
    start, render_cpu_start = time.perf_counter(), time.process_time()
    for _ in range(renders):
        unwrapped._renderer().rgbd(unwrapped.data, "overhead")
    end_cpu = time.process_time()
    return physics, time.perf_counter() - start, end_cpu - cpu_start, end_cpu - render_cpu_start


def resident_mb() -> float:
    """Resident memory now (VmRSS; the peak is ru_maxrss), 0 where /proc is missing."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def main(args: Args) -> None:
    import gymnasium as gym
    import mujoco

    import lgrasp_env  # noqa: F401
    from lgrasp_env.scene.one_time_compile import release_free_heap
    from policies.oracle_policy import OraclePolicy

    print(
        "| env | reset s | render s | execute s | episode s | raw mj_step + render s | overhead × "
        "| steps | episode CPU s | raw CPU s | overhead CPU × | own physics + render CPU s "
        "| overhead CPU × (own) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for env_id in args.envs:
        env = gym.make(
            env_id,
            object_set=args.object_set,
            report_timings=True,
            max_texture_size=args.max_texture_size,
            **({} if args.layout is None else {"layout": args.layout}),
        )
        policy = OraclePolicy()
        rows = []
        env_rss_mb = 0.0
        cpu_start = time.process_time()
        for seed in range(args.episodes, args.episodes + args.warmup):
            obs, _ = env.reset(seed=seed)
            policy.reset(env)
            env.step(policy.act(obs))
        warmup_cpu = time.process_time() - cpu_start
        for seed in range(args.episodes):
            cpu_start = time.process_time()
            start = time.perf_counter()
            obs, info = env.reset(seed=seed)
            reset_s = time.perf_counter() - start
            cpu = time.process_time() - cpu_start
            policy.reset(env)
            action = policy.act(obs)
            cpu_start = time.process_time()
            start = time.perf_counter()
            _, _, _, _, step = env.step(action)
            step_s = time.perf_counter() - start
            cpu += time.process_time() - cpu_start
            steps = info["physics_steps"] + step["physics_steps"]
            # The env's own memory, read while no replay MjData exists (each replay's is freed
            # and its heap given back before the next episode).
            env_rss_mb = max(env_rss_mb, resident_mb())
            replay_data = mujoco.MjData(env.unwrapped.builder.model)
            physics_raw, render_raw, raw_cpu, render_cpu = _raw_cost(
                env, replay_data, steps, renders=1
            )
            del replay_data
            release_free_heap()
            own_cpu = (
                info["timings"]["physics_cpu"]
                + step["timings"].get("physics_cpu", 0.0)
                + render_cpu
            )
            rows.append(
                (
                    reset_s,
                    info["timings"]["render"],
                    step_s,
                    reset_s + step_s,
                    physics_raw + render_raw,
                    steps,
                    cpu,
                    raw_cpu,
                    own_cpu,
                )
            )
        r = np.array(rows)
        mean = r.mean(axis=0)
        print(
            f"| {env_id} | {mean[0]:.3f} | {mean[1]:.3f} | {mean[2]:.3f} | {mean[3]:.3f} | "
            f"{mean[4]:.3f} | {mean[3] / mean[4]:.2f} | {mean[5]:.0f} | {mean[6]:.3f} | "
            f"{mean[7]:.3f} | {mean[6] / mean[7]:.2f} | {mean[8]:.3f} | {mean[6] / mean[8]:.2f} |"
        )
        last_resident_mb = resident_mb()
        if args.warmup:
            print(f"\n{env_id}: {args.warmup} untimed warm-up episode(s): {warmup_cpu:.2f} s CPU")
        print(
            f"\n{env_id}: largest resident memory after an episode (before the replay): "
            f"{env_rss_mb:.0f} MB"
        )
        env.close()
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"\npeak resident memory of this process (all envs built in turn): {rss_mb:.0f} MB")
    print(f"resident memory after the last env's episodes, before close: {last_resident_mb:.0f} MB")


if __name__ == "__main__":
    main(tyro.cli(Args, prog="python -m benchmarks.episode_timing"))
