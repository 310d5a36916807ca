"""Training mixtures of object sets: parsing, per-scene choice, and mesh twins left out."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest

from benchmarks.make_dataset import MakeDatasetArgs, plan_scene
from lgrasp_env.datasets.object_mixture import ObjectMixture, mesh_twins
from lgrasp_env.exceptions import UnknownNameError
from lgrasp_env.objects.object_model import CollisionGeom, ObjectModel, RestingPose, VisualSpec
from lgrasp_env.objects.object_set import ObjectSet


def test_parse_weights_and_errors() -> None:
    mixture = ObjectMixture.parse("scanned:3+primitives")
    assert mixture.components == (("scanned", 3.0), ("primitives", 1.0))
    assert mixture.test_set == "scanned" and not mixture.is_single
    assert mixture.fractions() == {"scanned": 0.75, "primitives": 0.25}
    assert ObjectMixture.parse("primitives").is_single
    assert ObjectMixture.parse("primitives", test_set="scanned").test_set == "scanned"
    with pytest.raises(UnknownNameError, match="object set 'scaned'.*Did you mean 'scanned'"):
        ObjectMixture.parse("scaned+primitives")
    for bad in ("scanned:0", "scanned:-1", "scanned:x", "scanned:nan"):
        with pytest.raises(ValueError, match="object_set: weight of 'scanned'"):
            ObjectMixture.parse(bad)
    with pytest.raises(ValueError, match="named twice"):
        ObjectMixture.parse("scanned+scanned:2")
    with pytest.raises(UnknownNameError, match="test object set"):
        ObjectMixture.parse("scanned", test_set="nope")


def test_plans_draw_training_sets_by_weight_and_test_scenes_from_the_test_set() -> None:
    args = MakeDatasetArgs(out=Path("unused"), object_set="scanned:3+primitives:1", seed=5)
    plans = [plan_scene(args, i) for i in range(4000)]
    train = Counter(p.object_set for p in plans if p.split == "train")
    assert train["scanned"] / sum(train.values()) == pytest.approx(0.75, abs=0.03)
    assert {p.object_set for p in plans if p.split != "train"} == {"scanned"}
    # The split, env and seed of a scene do not depend on the mixture (an old single-set
    # dataset plans exactly as before).
    single = MakeDatasetArgs(out=Path("unused"), object_set="scanned", seed=5)
    for mixed, plain in zip(plans[:200], (plan_scene(single, i) for i in range(200)), strict=True):
        assert (mixed.split, mixed.env_id, mixed.env_seed) == (
            plain.split,
            plain.env_id,
            plain.env_seed,
        )
        assert plain.object_set == "scanned"


def _meshed(tmp_path: Path, id_: str, mesh_text: str) -> ObjectModel:
    mesh = tmp_path / f"{id_}.obj"
    mesh.write_text(mesh_text)
    pose = RestingPose((1.0, 0.0, 0.0, 0.0), 0.02)
    return ObjectModel(
        id_,
        id_,
        "bottle",
        ("white",),
        (CollisionGeom("box", (0.02, 0.02, 0.02)),),
        (pose,),
        0.1,
        visual=VisualSpec(mesh_file=mesh),
    )


def test_mesh_twins_of_unseen_objects_are_found(tmp_path: Path) -> None:
    bottle = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
    objects = (
        _meshed(tmp_path, "dressing", bottle),
        _meshed(tmp_path, "new_dressing", bottle),  # same mesh, another label
        _meshed(tmp_path, "mustard", "v 0 0 0\nv 2 0 0\nv 0 2 0\nf 1 2 3\n"),
    )
    objects_set = ObjectSet("scanned", objects, seen_ids=frozenset({"dressing", "mustard"}))
    assert mesh_twins(objects_set) == ("dressing",)
    primitives = ObjectSet(
        "primitives", (_box_without_mesh("a"), _box_without_mesh("b")), frozenset({"a"})
    )
    assert mesh_twins(primitives) == ()  # one shape in two colours is not a shared mesh


def _box_without_mesh(id_: str) -> ObjectModel:
    pose = RestingPose((1.0, 0.0, 0.0, 0.0), 0.02)
    return ObjectModel(
        id_, id_, "box", ("red",), (CollisionGeom("box", (0.02, 0.02, 0.02)),), (pose,), 0.1
    )
