"""Render a grasp dataset in the Grasp-Anything layout (``--format lgd``: LGD's):
``python -m benchmarks.make_dataset``.

Scene ``i`` is fully determined by ``(seed, i)``: a per-scene generator picks its split
(train / test_seen on seen objects, test_unseen on unseen objects), single or cluttered env
and env seed, so any scene can be re-rendered from its manifest line. Scenes are added in
index order until ``--samples`` (image, object) samples exist. Workers render in any order,
but the main process appends manifest lines strictly in index order, each after the scene's
files are on disk; so the manifest is always a complete prefix. A rerun of the same command
keeps that prefix, deletes the files of scenes that never reached the manifest, and goes on.
Shard ``i // shard_size`` is recorded per scene, so a cluster can split the work by blocks.
"""

from __future__ import annotations

import json
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from benchmarks.data.scene_workers import SceneExecutor, SceneTask
from lgrasp_env.cli_errors import ConfigError, exit_on_config_error
from lgrasp_env.datasets import (
    ObjectMixture,
    append_manifest,
    read_manifest,
    remove_orphans,
    write_split,
)
from lgrasp_env.exceptions import LGraspError, UnknownNameError

CONFIG_FILE = "dataset_config.json"
ENV_SINGLE, ENV_CLUTTERED = "LangGrasp-Single-v0", "LangGrasp-Cluttered-v0"
BACKENDS = ("process", "ray")
SEED_STRIDE = 10_000_000  # env seed = seed * stride + scene index: distinct for every scene


@dataclass(frozen=True)
class MakeDatasetArgs:
    """Render scenes into the Grasp-Anything layout (resumable: rerun the same command)."""

    out: Path
    """Output folder; created if missing."""
    samples: int = 10_000
    """Target number of (image, object) samples; whole scenes are added until it is reached."""
    size: int = 416
    """Rendered image side in pixels (416 matches Grasp-Anything, 224 our models)."""
    workers: int = 1
    """Parallel workers (processes, or Ray actors), one env per worker."""
    backend: Literal["process", "ray"] = "process"
    """Local spawn-process pool, or Ray (``ray.init(num_cpus=workers)`` or ``--ray-address``)."""
    ray_address: str | None = None
    """Address of a running Ray cluster (``--out`` must then be on storage every node shares,
    with the project importable there); local Ray when unset."""
    object_set: str = "primitives"
    """Object set the envs draw from (``primitives``, ``scanned``, ``procedural``) or a
    mixture for training scenes, ``scanned:3+procedural:1+primitives:1`` (relative weights; a
    bare name weighs 1)."""
    test_object_set: str | None = None
    """Set of the test_seen / test_unseen scenes (default: the first set of ``object_set``)."""
    layout: Literal["sparse", "packed"] = "sparse"
    """Scene layout (the envs' ``layout``): ``sparse`` as the -v0 envs, or ``packed`` (convex
    footprints apart: denser clutter, several times faster on scanned objects)."""
    format: Literal["grasp-anything", "lgd"] = "grasp-anything"
    """File layout: ``grasp-anything`` (Grasp-Anything's folders; what policies.train reads)
    or ``lgd`` (the folders LGD's loader reads: positive_grasp/, prompt/, image/, mask/). Not
    ``--layout``: that flag already places the objects on the table."""
    single_fraction: float = 0.3
    """Fraction of scenes with a single object; the rest are cluttered."""
    test_seen_fraction: float = 0.1
    """Fraction of scenes held out (distinct seeds) on seen objects: the ``test_seen`` split."""
    test_unseen_fraction: float = 0.1
    """Fraction of scenes on unseen objects: the ``test_unseen`` split."""
    seed: int = 0
    """Master seed; scene ``i`` uses env seed ``seed * 10_000_000 + i``."""
    shard_size: int = 100
    """Scenes per shard (a fixed block of scene indices, recorded in the manifest)."""
    depth: bool = True
    """Also write ``depth/<id>.npy`` (float32 metres)."""
    jpeg_quality: int = 95
    """JPEG quality of ``image/<id>.jpg``."""
    instance_masks: bool = True
    """Also write ``instance_mask/<id>.png`` (uint8: k + 1 on object k's pixels, from the
    simulator's segmentation); ``python -m benchmarks.add_instance_masks`` adds them to a
    dataset made without."""
    max_scenes: int | None = None
    """Stop after this many new scenes (a partial run; rerun to continue)."""

    def generation_config(self) -> dict[str, Any]:
        """The fields that decide the content; a resume must not change them."""
        skip = {"out", "samples", "workers", "backend", "ray_address", "max_scenes"}
        return {k: v for k, v in asdict(self).items() if k not in skip}

    def mixture(self) -> ObjectMixture:
        return ObjectMixture.parse(self.object_set, self.test_object_set)


# Fields added after datasets were made: a stored config without them had these values.
ADDED_FIELDS = {
    "test_object_set": None,
    "layout": "sparse",
    "format": "grasp-anything",
    "instance_masks": False,
}
# Both reference loaders scale labels by output_size / 416: other image sizes are mislabelled.
REFERENCE_SIZE = 416


class ReferenceSizeWarning(UserWarning):
    """The dataset's image size is not the one the reference loaders assume."""


def warn_reference_size(args: MakeDatasetArgs) -> None:
    if args.size != REFERENCE_SIZE:
        reader = "LGD's loader" if args.format == "lgd" else "Grasp-Anything's reference loader"
        warnings.warn(
            f"--size {args.size}: {reader} hard-codes {REFERENCE_SIZE}-px images (it scales "
            f"every label by output_size / {REFERENCE_SIZE}), so it would mislabel these "
            f"grasps; use --size {REFERENCE_SIZE} for it (policies.data.GraspAnythingDataset "
            "reads any size)",
            ReferenceSizeWarning,
            stacklevel=3,
        )
    if args.format == "lgd" and "_" in str(args.out):
        warnings.warn(
            f"--out {args.out}: LGD's loader splits the whole file path at '_'; give it a "
            "dataset path without underscores",
            ReferenceSizeWarning,
            stacklevel=3,
        )


def layout_folders(args: MakeDatasetArgs) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The (per-scene, per-sample) folders of the chosen file layout."""
    from lgrasp_env.datasets import LGD_SAMPLE_DIRS, LGD_SCENE_DIRS, MASK_DIR
    from lgrasp_env.datasets.grasp_anything_layout import SAMPLE_DIRS, SCENE_DIRS

    if args.format == "lgd":  # instance_mask/ (per scene) beside LGD's own per-sample mask/
        return (*LGD_SCENE_DIRS, MASK_DIR), LGD_SAMPLE_DIRS
    return SCENE_DIRS, SAMPLE_DIRS


def plan_scene(args: MakeDatasetArgs, index: int) -> SceneTask:
    """Scene ``index``'s split, env and seed, from its own generator (order-independent)."""
    rng = np.random.default_rng([args.seed, index])
    u_split, u_single = rng.random(2)
    mixture = args.mixture()
    object_set = mixture.test_set
    if u_split < args.test_unseen_fraction:
        split, object_split = "test_unseen", "unseen"
    elif u_split < args.test_unseen_fraction + args.test_seen_fraction:
        split, object_split = "test_seen", "seen"
    else:
        split, object_split = "train", "seen"
        if not mixture.is_single:  # a third draw: single-set plans stay as they were
            object_set = mixture.choose(float(rng.random()))
    env_id = ENV_SINGLE if u_single < args.single_fraction else ENV_CLUTTERED
    return SceneTask(
        index,
        f"{index:08d}",
        split,
        env_id,
        object_split,
        args.seed * SEED_STRIDE + index,
        index // args.shard_size,
        object_set,
    )


def _check_config(args: MakeDatasetArgs) -> None:
    path = args.out / CONFIG_FILE
    wanted = args.generation_config()
    if path.exists():
        stored = json.loads(path.read_text())
        stored = {**ADDED_FIELDS, **stored}
        if not stored["instance_masks"] and wanted["instance_masks"] and _masks_complete(args.out):
            stored["instance_masks"] = True  # backfilled by add_instance_masks: masks go on
        diff = {k: (stored.get(k), v) for k, v in wanted.items() if stored.get(k) != v}
        if "instance_masks" in diff:
            fix = (
                "resume with --instance-masks"
                if stored["instance_masks"]
                else "resume with --no-instance-masks, or first add the masks with "
                f"python -m benchmarks.add_instance_masks --data {args.out}"
            )
            raise LGraspError(
                f"{args.out} was generated with instance_masks={stored['instance_masks']} "
                f"and this run asks for {wanted['instance_masks']}: {fix}"
            )
        if diff:
            changes = ", ".join(f"{k}: {old!r} -> {new!r}" for k, (old, new) in diff.items())
            raise LGraspError(
                f"{args.out} was generated with other settings ({changes}); "
                "use the same settings to resume, or a new --out"
            )
    else:
        path.write_text(json.dumps(wanted, indent=2, sort_keys=True) + "\n")


def _masks_complete(out: Path) -> bool:
    """Whether every manifest scene has its instance mask (a dataset made without masks and
    backfilled since)."""
    from lgrasp_env.datasets import instance_mask_path

    return all(instance_mask_path(out, r["id"]).is_file() for r in read_manifest(out))


def write_splits(out: Path, records: list[dict[str, Any]]) -> dict[str, int]:
    """Stem lists per split from the manifest (Grasp-Anything's seen = train + test_seen)."""
    by_split: dict[str, list[str]] = {"train": [], "test_seen": [], "test_unseen": []}
    for record in records:
        by_split[record["split"]].extend(record["samples"])
    for name, stems in by_split.items():
        write_split(out, name, stems)
    write_split(out, "seen", by_split["train"] + by_split["test_seen"])
    write_split(out, "unseen", by_split["test_unseen"])
    return {name: len(stems) for name, stems in by_split.items()}


def make_dataset(args: MakeDatasetArgs) -> dict[str, Any]:
    """Generate (or resume) the dataset; returns a summary with the measured throughput."""
    from tqdm import tqdm

    if args.backend not in BACKENDS:
        raise UnknownNameError("backend", args.backend, BACKENDS)
    if args.workers < 1 or args.samples < 1 or args.shard_size < 1:
        raise ConfigError(
            f"workers, samples, shard_size must be >= 1: {args.workers}, "
            f"{args.samples}, {args.shard_size}"
        )
    fractions = (args.single_fraction, args.test_seen_fraction, args.test_unseen_fraction)
    if min(fractions) < 0 or args.single_fraction > 1 or sum(fractions[1:]) > 1:
        raise ConfigError(
            "fractions must lie in [0, 1] with test_seen + test_unseen <= 1, got single "
            f"{fractions[0]}, test_seen {fractions[1]}, test_unseen {fractions[2]}"
        )
    args.mixture()  # a bad set name or weight fails here, before anything is written
    warn_reference_size(args)
    args.out.mkdir(parents=True, exist_ok=True)
    _check_config(args)
    records = read_manifest(args.out, repair=True)
    if [r["index"] for r in records] != list(range(len(records))):
        raise LGraspError(f"{args.out}/manifest.jsonl is not a prefix of scene indices")
    folders = layout_folders(args)
    removed = remove_orphans(args.out, [r["id"] for r in records], *folders)
    total = sum(len(r["samples"]) for r in records)
    start_total, start_time, new_scenes = total, time.perf_counter(), 0
    if total < args.samples and args.max_scenes != 0:
        bar = tqdm(total=args.samples, initial=total, unit="sample", desc="make_dataset")
        executor = SceneExecutor(args)
        buffer: dict[int, dict[str, Any]] = {}
        next_index = committed = len(records)
        stop = False
        try:
            while True:
                while not stop and next_index - committed < 3 * args.workers:
                    executor.submit(plan_scene(args, next_index))
                    next_index += 1
                if stop:
                    break
                record = executor.next_done()
                buffer[record["index"]] = record
                while committed in buffer and not stop:
                    record = buffer.pop(committed)
                    append_manifest(args.out, record)
                    records.append(record)
                    committed, new_scenes = committed + 1, new_scenes + 1
                    total += len(record["samples"])
                    bar.total = max(bar.total, total)  # the last scene may overshoot
                    bar.update(len(record["samples"]))
                    bar.set_postfix(scenes=committed)
                    stop = total >= args.samples or new_scenes == args.max_scenes
        finally:
            executor.drain()
            bar.close()
        removed += remove_orphans(args.out, [r["id"] for r in records], *folders)
    elapsed = time.perf_counter() - start_time
    return {
        "out": str(args.out),
        "scenes": len(records),
        "samples": total,
        "new_scenes": new_scenes,
        "new_samples": total - start_total,
        "seconds": round(elapsed, 2),
        "samples_per_s": round((total - start_total) / elapsed, 3) if elapsed > 0 else 0.0,
        "removed_orphans": len(removed),
        "splits": write_splits(args.out, records),
    }


PROG = "python -m benchmarks.make_dataset"


def main() -> None:
    import tyro

    args = tyro.cli(MakeDatasetArgs, prog=PROG)
    # Bad settings (unknown set, weights, counts, a resume with other settings) end with one
    # line and exit status 2, as benchmarks.run does; LGRASP_TRACEBACK=1 shows the traceback.
    with exit_on_config_error(PROG):
        summary = make_dataset(args)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
