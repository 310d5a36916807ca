"""AssetCache entries: a finished entry is never taken from under a reader, except by a forced
rebuild, and neither leaves temporary folders behind."""

from __future__ import annotations

from pathlib import Path

import pytest

from lgrasp_env.objects.object_model import CollisionGeom, ObjectModel, RestingPose
from lgrasp_env.objects.scanned.asset_cache import AssetCache

KEY = "0123456789abcdef0123"


def _builder(hull_text: str):
    """A build writing one hull file with ``hull_text`` and an object that uses it."""

    def build(out: Path) -> tuple[ObjectModel, dict[str, str]]:
        hull = out / "hull_0.obj"
        hull.write_text(hull_text)
        geom = CollisionGeom(type="mesh", mesh_file=hull, volume=1e-6)
        model = ObjectModel(
            id="thing",
            name="thing",
            category="thing",
            colors=("red",),
            collision=(geom,),
            resting_poses=(RestingPose(quat=(1.0, 0.0, 0.0, 0.0), height=0.01),),
            mass=0.1,
        )
        return model, {"built_by": hull_text}

    return build


def test_a_second_build_of_a_finished_entry_keeps_the_first(tmp_path):
    # Two benchmark workers building the same object on a fresh cache: the one that finishes
    # second must not delete the files the first one's env is compiling from.
    cache = AssetCache(tmp_path)
    first, _ = cache.store("thing", KEY, _builder("v first"))
    hull = first.collision[0].mesh_file
    with open(hull) as reader:  # the first worker's env, reading
        second, stats = cache.store("thing", KEY, _builder("v second"))
        assert hull.read_text() == "v first" and reader.read() == "v first"
    assert second.collision[0].mesh_file == hull and stats == {"built_by": "v first"}
    assert [p.name for p in tmp_path.iterdir()] == [f"thing-{KEY}"]


def test_a_forced_rebuild_replaces_the_entry(tmp_path):
    cache = AssetCache(tmp_path)
    cache.store("thing", KEY, _builder("v first"))
    model, stats = cache.store("thing", KEY, _builder("v second"), replace=True)
    assert model.collision[0].mesh_file.read_text() == "v second"
    assert stats == {"built_by": "v second"}
    assert cache.load("thing", KEY)[1] == {"built_by": "v second"}
    assert [p.name for p in tmp_path.iterdir()] == [f"thing-{KEY}"]


def test_a_failed_swap_keeps_the_replaced_entry(tmp_path, monkeypatch):
    import os

    cache = AssetCache(tmp_path)
    cache.store("thing", KEY, _builder("v first"))
    real_replace = os.replace

    def failing(src, dst):  # the new build cannot be moved into place (a full disc, say)
        if Path(src).name.startswith(".tmp-") and not Path(src).name.endswith("-replaced"):
            raise OSError("no space left")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing)
    with pytest.raises(OSError, match="no space left"):
        cache.store("thing", KEY, _builder("v second"), replace=True)
    assert cache.load("thing", KEY)[1] == {"built_by": "v first"}
    assert [p.name for p in tmp_path.iterdir()] == [f"thing-{KEY}"]
