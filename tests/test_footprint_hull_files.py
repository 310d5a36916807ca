"""Packed footprints read hull OBJ files without trimesh (same vertices), so an env that packs
does not import trimesh, scipy and networkx (~60 MB) into its process."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import trimesh

from lgrasp_env.scene.object_footprint import _mesh_vertices


def test_obj_vertices_equal_trimesh_and_bad_files_are_named(tmp_path):
    hull = trimesh.convex.convex_hull(np.random.default_rng(0).normal(size=(60, 3)) * 0.03)
    path = tmp_path / "hull_0.obj"
    hull.export(path)
    expected = np.asarray(trimesh.load(path, force="mesh", process=False).vertices, float)
    assert np.array_equal(_mesh_vertices(path), expected) and len(expected) > 10
    stl = tmp_path / "hull_0.stl"
    hull.export(stl)  # other formats still go through trimesh
    assert _mesh_vertices(stl).shape[1] == 3
    empty = tmp_path / "empty.obj"
    empty.write_text("# no vertices\n")
    with pytest.raises(ValueError, match="empty.obj: no vertices"):
        _mesh_vertices(empty)


def test_a_packed_scanned_episode_does_not_import_trimesh():
    import gymnasium as gym

    import lgrasp_env  # noqa: F401

    # Built (and cached) here first: building objects uses trimesh, an episode must not.
    gym.make("LangGrasp-Cluttered-v1", object_set="scanned").close()
    code = (
        "import sys, gymnasium as gym, lgrasp_env\n"
        "env = gym.make('LangGrasp-Cluttered-v1', object_set='scanned')\n"
        "env.reset(seed=0)\n"
        "assert env.unwrapped.layout == 'packed'\n"
        "print(sorted(m for m in ('trimesh', 'scipy', 'networkx') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout + out.stderr
