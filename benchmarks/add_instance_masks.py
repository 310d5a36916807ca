"""Add ``instance_mask/<id>.png`` to a dataset made before masks existed:
``python -m benchmarks.add_instance_masks --data DIR [--workers 2] [--max-scenes N]``.

Every manifest scene is rebuilt from its record (env id, object set and split, seed; image
size and layout from ``dataset_config.json``; the same ``gym.make`` arguments as
``make_dataset``), reset only (no ``describe_scene``: its grasp labelling is the expensive
part), segmented and written as ``make_dataset --instance-masks`` writes it. A scene counts as
rebuilt only if its render matches the stored JPEG (mean absolute difference at most
``--max-rgb-difference``) and its objects match ``scene_description``; otherwise it is an
error naming the scene and no mask is written. Scenes that have a mask are skipped, so a
rerun resumes.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.make_dataset import ADDED_FIELDS, CONFIG_FILE, MakeDatasetArgs
from lgrasp_env.cli_errors import ConfigError, exit_on_config_error
from lgrasp_env.datasets import MASK_DIR, image_path, instance_mask_path, read_manifest
from lgrasp_env.exceptions import LGraspError

# Measured on the household data (224 px, JPEG quality 95): the same scene differs by JPEG
# noise, 1.05 grey levels on average (max 1.81 over 40 scenes); the scene of the next seed by
# 13.7-120 (8 scenes). The bound sits between, ~3x above the noise.
MAX_RGB_DIFFERENCE = 5.0


@dataclass(frozen=True)
class AddInstanceMasksArgs:
    """Write the instance masks of an existing dataset's scenes (resumable)."""

    data: Path
    """Dataset made by ``benchmarks.make_dataset`` (its manifest, config, images)."""
    out_masks: Path | None = None
    """Where the masks go: a dataset root (masks in ``OUT/instance_mask/``) or an
    ``instance_mask`` folder itself; default ``DATA`` (where the loader looks for them)."""
    workers: int = 1
    """Parallel worker processes (spawn), one env per worker and env id."""
    max_scenes: int | None = None
    """Stop after this many new masks (rerun to continue)."""
    max_rgb_difference: float = MAX_RGB_DIFFERENCE
    """Largest mean absolute RGB difference (grey levels) between the rebuilt scene and the
    stored JPEG for the scene to count as the same."""

    def mask_root(self) -> Path:
        out = self.out_masks or self.data
        return out.parent if out.name == MASK_DIR else out


def dataset_args(data: Path) -> MakeDatasetArgs:
    """The ``make_dataset`` settings a dataset was generated with (what SceneRenderer needs)."""
    path = data / CONFIG_FILE
    if not path.is_file():
        raise ConfigError(f"--data {data}: no {CONFIG_FILE}; not a make_dataset dataset")
    stored = {**ADDED_FIELDS, **json.loads(path.read_text())}
    if stored["format"] != "grasp-anything":
        raise ConfigError(
            f"--data {data}: format {stored['format']!r}; only the grasp-anything layout has "
            "scene_description/ to check against (LGD's layout has per-sample mask/ already)"
        )
    fields = MakeDatasetArgs.__dataclass_fields__
    return MakeDatasetArgs(out=data, **{k: v for k, v in stored.items() if k in fields})


class MaskBackfiller:
    """Rebuilds scenes and writes their masks; one per worker process."""

    def __init__(self, data: Path, mask_root: Path, max_rgb_difference: float) -> None:
        from benchmarks.data.scene_workers import SceneRenderer

        self.data, self.mask_root, self.bound = data, mask_root, max_rgb_difference
        self.renderer = SceneRenderer(dataset_args(data))

    def add(self, record: dict[str, Any]) -> dict[str, Any]:
        """Mask one scene; returns ``{"id", "rgb_difference", "error"}`` (error None if written)."""
        from PIL import Image

        from benchmarks.data.scene_workers import instance_labels
        from lgrasp_env.datasets import read_scene_description, write_instance_mask

        scene_id = record["id"]
        env = self.renderer.env(record["env_id"], record["object_set"], record["object_split"])
        obs, info = env.reset(seed=record["seed"])
        stored = np.asarray(Image.open(image_path(self.data, scene_id)).convert("RGB"))
        result: dict[str, Any] = {"id": scene_id, "rgb_difference": None, "error": None}
        if stored.shape != obs["rgb"].shape:
            result["error"] = f"image {stored.shape} but the rebuilt scene is {obs['rgb'].shape}"
            return result
        difference = float(np.abs(obs["rgb"].astype(np.float64) - stored).mean())
        result["rgb_difference"] = round(difference, 3)
        names_of = {o["instance"]: o["name"] for o in info["objects"]}
        rebuilt = [names_of.get(instance, f"<no {instance}>") for instance in record["instances"]]
        listed = read_scene_description(self.data, scene_id)[1]
        if difference > self.bound:
            result["error"] = (
                f"the rebuilt image differs from the stored one by {difference:.2f} grey levels "
                f"on average (bound {self.bound})"
            )
        elif rebuilt != listed:
            result["error"] = f"rebuilt objects {rebuilt} but scene_description lists {listed}"
        else:
            labels = instance_labels(env.unwrapped.segmentation(), info, record["instances"])
            write_instance_mask(self.mask_root, scene_id, labels)
        return result

    def close(self) -> None:
        self.renderer.close()


_BACKFILLER: MaskBackfiller | None = None


def _init_worker(data: Path, mask_root: Path, bound: float) -> None:
    global _BACKFILLER
    _BACKFILLER = MaskBackfiller(data, mask_root, bound)


def _add_in_worker(record: dict[str, Any]) -> dict[str, Any]:
    assert _BACKFILLER is not None, "worker used before _init_worker"
    return _BACKFILLER.add(record)


def add_instance_masks(args: AddInstanceMasksArgs) -> dict[str, Any]:
    """Write the missing masks; returns a summary with the measured speed. Raises
    ``LGraspError`` naming every scene that did not rebuild (its mask is not written)."""
    from tqdm import tqdm

    if args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    if args.max_scenes is not None and args.max_scenes < 0:
        raise ConfigError(f"--max-scenes must be >= 0, got {args.max_scenes}")
    dataset_args(args.data)  # a missing or foreign config fails before any env is built
    mask_root = args.mask_root()
    records = [r for r in read_manifest(args.data) if "error" not in r]
    missing = [r for r in records if not instance_mask_path(mask_root, r["id"]).is_file()]
    todo = missing[: args.max_scenes] if args.max_scenes is not None else missing
    results: list[dict[str, Any]] = []
    start = time.perf_counter()
    with tqdm(total=len(todo), unit="scene", desc="add_instance_masks") as bar:
        if args.workers == 1 or len(todo) <= 1:
            backfiller = MaskBackfiller(args.data, mask_root, args.max_rgb_difference)
            try:
                for record in todo:
                    results.append(backfiller.add(record))
                    bar.update()
            finally:
                backfiller.close()
        else:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            context = multiprocessing.get_context("spawn")
            init = (args.data, mask_root, args.max_rgb_difference)
            with ProcessPoolExecutor(args.workers, context, _init_worker, init) as pool:
                for result in pool.map(_add_in_worker, todo, chunksize=4):
                    results.append(result)
                    bar.update()
    elapsed = time.perf_counter() - start
    differences = [r["rgb_difference"] for r in results if r["rgb_difference"] is not None]
    failed = [r for r in results if r["error"]]
    summary = {
        "data": str(args.data),
        "masks": str(mask_root / MASK_DIR),
        "scenes": len(records),
        "skipped": len(records) - len(missing),  # masked already
        "written": len(results) - len(failed),
        "failed": len(failed),
        "seconds": round(elapsed, 2),
        "scenes_per_s": round(len(results) / elapsed, 3) if elapsed > 0 else 0.0,
        "rgb_difference_max": max(differences, default=None),
        "rgb_difference_mean": round(float(np.mean(differences)), 3) if differences else None,
    }
    if failed:
        listed = "; ".join(f"scene {r['id']}: {r['error']}" for r in failed[:5])
        more = f" (and {len(failed) - 5} more)" if len(failed) > 5 else ""
        raise LGraspError(
            f"{len(failed)} scene(s) did not rebuild as stored, no mask written for them: "
            f"{listed}{more}; summary {json.dumps(summary)}"
        )
    return summary


PROG = "python -m benchmarks.add_instance_masks"


def main() -> None:
    import tyro

    args = tyro.cli(AddInstanceMasksArgs, prog=PROG)
    with exit_on_config_error(PROG):
        summary = add_instance_masks(args)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
