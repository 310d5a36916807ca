"""Scene workers for ``benchmarks.make_dataset``: render one scene into the layout, in-process,
on a spawn-process pool or on Ray actors (one env per worker and env id in each case).

A scene is fully determined by its ``SceneTask``, so the backend and the number of workers
change only the order in which records come back, never the files written.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from lgrasp_env.datasets import write_instance_mask, write_lgd_scene, write_scene
from lgrasp_env.exceptions import SceneError
from lgrasp_env.paths import PROJECT_ROOT

MAX_ATTEMPTS = 5
RETRY_SEED_OFFSET = 2**40

if TYPE_CHECKING:
    import gymnasium as gym

    from benchmarks.make_dataset import MakeDatasetArgs


@dataclass(frozen=True)
class SceneTask:
    """One scene to render: everything a worker needs, and what the manifest records."""

    index: int
    scene_id: str
    split: str
    env_id: str
    object_split: str
    env_seed: int
    shard: int
    object_set: str = "primitives"


def scene_text(names: list[str]) -> str:
    """A Grasp-Anything-style scene sentence listing the objects."""
    if not names:
        return "An empty table."
    listed = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
    return f"A table with {'a ' if len(names) == 1 else ''}{listed}."


def instance_masks(
    env: Any, info: dict[str, Any], scene: list[dict[str, Any]], samples: dict[int, Any]
) -> dict[int, Any]:
    """Object ``k``'s pixels (bool) for every sample index, from the simulator's segmentation
    of the observation camera."""
    body_of = {o["instance"]: o["segmentation_id"] for o in info["objects"]}
    segmentation = env.unwrapped.segmentation()
    return {k: segmentation == body_of[scene[k]["instance"]] for k in samples}


def instance_labels(segmentation: Any, info: dict[str, Any], instances: list[str]) -> Any:
    """The scene's uint8 label image: ``k + 1`` on the pixels of ``instances[k]`` (the scene's
    object-name list), 0 on everything else; ``segmentation`` is the observation camera's
    (``env.unwrapped.segmentation()``), body ids from ``info["objects"]``."""
    import numpy as np

    body_of = {o["instance"]: o["segmentation_id"] for o in info["objects"]}
    labels = np.zeros(segmentation.shape, dtype=np.uint8)
    for k, instance in enumerate(instances):
        labels[segmentation == body_of[instance]] = k + 1
    return labels


class SceneRenderer:
    """Renders SceneTasks into the layout; holds one env per (env id, object set, split)."""

    def __init__(self, args: MakeDatasetArgs):
        for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
            os.environ.setdefault(var, "1")  # one scene per core; no nested thread pools
        os.environ.setdefault("MUJOCO_GL", "egl")
        self.args = args
        self.envs: dict[tuple[str, str], gym.Env] = {}

    def env(self, env_id: str, object_set: str, object_split: str) -> gym.Env:
        import gymnasium as gym

        import lgrasp_env  # noqa: F401  (registers the env ids)
        from lgrasp_env.datasets.object_mixture import training_object_set

        key = (env_id, object_set, object_split)
        if key not in self.envs:
            self.envs[key] = gym.make(
                env_id,
                object_set=training_object_set(object_set),
                object_split=object_split,
                image_size=self.args.size,
                randomize=True,
                layout=self.args.layout,
            )
        return self.envs[key]

    def render(self, task: SceneTask) -> dict[str, Any]:
        record: dict[str, Any] = {
            "id": task.scene_id,
            "index": task.index,
            "seed": task.env_seed,
            "env_id": task.env_id,
            "object_set": task.object_set,
            "object_split": task.object_split,
            "split": task.split,
            "image_size": self.args.size,
            "shard": task.shard,
        }
        env = self.env(task.env_id, task.object_set, task.object_split)
        # A layout that cannot be placed is retried on seeds no other scene uses (a large
        # offset); the seed that worked goes into the manifest, so the scene stays reproducible.
        for attempt in range(MAX_ATTEMPTS):
            record["seed"] = task.env_seed + attempt * RETRY_SEED_OFFSET
            try:
                obs, info = env.reset(seed=record["seed"])
                break
            except SceneError as error:
                failure = str(error)
        else:
            return {**record, "object_ids": [], "instances": [], "samples": [], "error": failure}
        # Segmented straight after reset, as the backfill (add_instance_masks) does without
        # describe_scene: both must write the same bytes.
        masks = getattr(self.args, "instance_masks", False)
        segmentation = env.unwrapped.segmentation() if masks else None
        scene = env.unwrapped.describe_scene()
        names = [r["name"] for r in scene]
        samples = {
            i: (r["instruction"], r["rectangles"]) for i, r in enumerate(scene) if r["rectangles"]
        }
        all_names = [o["name"] for o in info.get("objects", scene)]
        common = dict(
            depth=obs["depth"] if self.args.depth else None, jpeg_quality=self.args.jpeg_quality
        )
        if getattr(self.args, "format", "grasp-anything") == "lgd":
            stems = write_lgd_scene(
                self.args.out, task.scene_id, obs["rgb"], scene_text(all_names), names,
                samples, instance_masks(env, info, scene, samples), **common,
            )  # fmt: skip
        else:
            stems = write_scene(
                self.args.out, task.scene_id, obs["rgb"], scene_text(all_names), names,
                samples, **common,
            )  # fmt: skip
        if segmentation is not None:
            labels = instance_labels(segmentation, info, [r["instance"] for r in scene])
            write_instance_mask(self.args.out, task.scene_id, labels)
        record["object_ids"] = [r["object_id"] for r in scene]
        record["instances"] = [r["instance"] for r in scene]
        record["samples"] = stems
        return record

    def close(self) -> None:
        for env in self.envs.values():
            env.close()


_RENDERER: SceneRenderer | None = None


def _init_worker(args: MakeDatasetArgs) -> None:
    global _RENDERER
    _RENDERER = SceneRenderer(args)


def _render_in_worker(task: SceneTask) -> dict[str, Any]:
    assert _RENDERER is not None, "worker used before _init_worker"
    return _RENDERER.render(task)


def prebuild_object_sets(args: MakeDatasetArgs) -> None:
    """Load every object set of the dataset here, before the workers start. A set that builds
    its objects on first load (``scanned``: about 8 min on 2 cores from an empty cache) then
    builds them once, in parallel, and every worker reads them from the cache; otherwise each
    worker would build them all itself, at the same time."""
    from lgrasp_env.datasets.object_mixture import training_object_set

    mixture = args.mixture()
    for name in dict.fromkeys([*(name for name, _ in mixture.components), mixture.test_set]):
        training_object_set(name)


class SceneExecutor:
    """Submit tasks, take back finished records in any order; ``drain`` discards the rest."""

    def __init__(self, args: MakeDatasetArgs):
        self.args, self.queue, self.pending = args, [], set()
        self.backend = args.backend if args.workers > 1 or args.backend == "ray" else "inline"
        if self.backend == "inline":
            self.renderer = SceneRenderer(args)
            return
        if args.ray_address is None:  # the workers share this machine's asset cache
            prebuild_object_sets(args)
        if self.backend == "process":
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self.pool = ProcessPoolExecutor(
                args.workers, multiprocessing.get_context("spawn"), _init_worker, (args,)
            )
        else:
            self._start_ray()

    def _start_ray(self) -> None:
        import ray

        self.ray, self.started_ray = ray, not ray.is_initialized()
        if self.started_ray:
            path = os.pathsep.join(
                p for p in (str(PROJECT_ROOT), os.environ.get("PYTHONPATH")) if p
            )
            runtime_env = {"env_vars": {"PYTHONPATH": path, "OMP_NUM_THREADS": "1"}}
            kwargs: dict[str, Any] = {"runtime_env": runtime_env, "log_to_driver": False}
            if self.args.ray_address is None:
                kwargs.update(num_cpus=self.args.workers, include_dashboard=False)
            ray.init(address=self.args.ray_address, **kwargs)
        actor_cls = ray.remote(num_cpus=1)(SceneRenderer)
        self.actors = [actor_cls.remote(self.args) for _ in range(self.args.workers)]
        self.load = dict.fromkeys(range(len(self.actors)), 0)
        self.owner: dict[Any, int] = {}

    def submit(self, task: SceneTask) -> None:
        if self.backend == "inline":
            self.queue.append(task)
        elif self.backend == "process":
            self.pending.add(self.pool.submit(_render_in_worker, task))
        else:  # the least busy actor; each keeps at most a couple of tasks queued
            actor = min(self.load, key=self.load.get)
            ref = self.actors[actor].render.remote(task)
            self.load[actor] += 1
            self.owner[ref] = actor
            self.pending.add(ref)

    def next_done(self) -> dict[str, Any]:
        if self.backend == "inline":
            return self.renderer.render(self.queue.pop(0))
        if self.backend == "process":
            from concurrent.futures import FIRST_COMPLETED, wait

            done, _ = wait(self.pending, return_when=FIRST_COMPLETED)
            future = done.pop()
            self.pending.discard(future)
            return future.result()
        (ref,), _ = self.ray.wait(list(self.pending), num_returns=1)
        self.pending.discard(ref)
        self.load[self.owner.pop(ref)] -= 1
        return self.ray.get(ref)

    def drain(self) -> None:
        """Cancel what has not started and wait for what has, so no file is written later."""
        self.queue.clear()
        if self.backend == "process":
            self.pool.shutdown(wait=True, cancel_futures=True)
        elif self.backend == "ray":
            if self.pending:
                self.ray.wait(list(self.pending), num_returns=len(self.pending))
            if self.started_ray:
                self.ray.shutdown()
        else:
            self.renderer.close()
