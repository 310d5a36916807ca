"""Scanned-object pipeline on a tiny synthetic textured box (real trimesh, CoACD, MuJoCo)."""

from __future__ import annotations

import dataclasses
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from lgrasp_env.exceptions import AssetError, UnknownNameError
from lgrasp_env.objects.object_set import ObjectSet
from lgrasp_env.objects.scanned import convex_decomposition
from lgrasp_env.objects.scanned.antipodal_sampler import (
    AntipodalConfig,
    fingertip_depth,
    sample_antipodal_grasps,
)
from lgrasp_env.objects.scanned.asset_cache import AssetCache
from lgrasp_env.objects.scanned.object_builder import BuildConfig, build_object
from lgrasp_env.objects.scanned.object_meta import read_object_meta
from lgrasp_env.objects.scanned.object_split import DEFAULT_SPLIT_FILE, load_seen_ids
from lgrasp_env.objects.scanned.resting_poses import quat_to_matrix
from lgrasp_env.objects.scanned.scanned_set import make_scanned_set
from lgrasp_env.objects.scanned.validation_scene import build_scene_spec, settle, warning_count

BOX = (0.05, 0.07, 0.11)  # m; 0.11 is wider than the 2F-85 can open
DENSITY = 400.0


def write_png(path: Path, size: int = 4) -> None:
    """A tiny valid RGB PNG (checkerboard), without needing an image library."""
    rows = b"".join(
        b"\x00"
        + bytes(c for x in range(size) for c in ((255, 0, 0) if (x + y) % 2 else (0, 0, 255)))
        for y in range(size)
    )

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return len(data).to_bytes(4, "big") + body + zlib.crc32(body).to_bytes(4, "big")

    header = size.to_bytes(4, "big") * 2 + bytes([8, 2, 0, 0, 0])
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows))
        + chunk(b"IEND", b"")
    )


def write_textured_box(folder: Path, size=BOX, offset=(0.3, -0.2, 0.1), scale=1.0) -> Path:
    """YCB-layout folder with a box OBJ (4 UV'd corners per face), off-centre like a scan."""
    folder.mkdir(parents=True)
    half = np.asarray(size) / 2 * scale
    lines, faces = ["mtllib textured.mtl", "usemtl material_0"], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = [a for a in range(3) if a != axis]
            corners = []
            for cu, cv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis], p[u], p[v] = sign * half[axis], cu * half[u], cv * half[v]
                corners.append(p + np.asarray(offset) * scale)
            base = len(faces) * 2 + 1
            for p, (tu, tv) in zip(corners, ((0, 0), (1, 0), (1, 1), (0, 1)), strict=True):
                lines += [f"v {p[0]:.6f} {p[1]:.6f} {p[2]:.6f}", f"vt {tu} {tv}"]
            quad = [base + i for i in range(4)]
            normal_ok = np.cross(corners[1] - corners[0], corners[2] - corners[0])[axis] * sign > 0
            order = quad if normal_ok else quad[::-1]
            faces += [(order[0], order[1], order[2]), (order[0], order[2], order[3])]
    # Faces after all vertices, indices counted per 4-vertex face.
    lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in faces]
    (folder / "textured.obj").write_text("\n".join(lines) + "\n")
    (folder / "textured.mtl").write_text("newmtl material_0\nKd 1 1 1\nmap_Kd texture_map.png\n")
    write_png(folder / "texture_map.png")
    return folder


CONFIG = BuildConfig(density=DENSITY)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("objects")
    folder = write_textured_box(root / "test_box")
    cache = AssetCache(tmp_path_factory.mktemp("cache"))
    start = time.perf_counter()
    model, report = build_object(folder, CONFIG, cache)
    return folder, cache, model, report, time.perf_counter() - start


def test_box_builds_decomposes_and_settles_without_warnings(built):
    import mujoco

    _, _, model, report, _ = built
    assert not report.cached and 1 <= report.hulls <= CONFIG.coacd.max_convex_hull
    assert all(g.type == "mesh" and g.mesh_file.is_file() and g.volume > 0 for g in model.collision)
    volume = sum(g.volume for g in model.collision)
    assert volume == pytest.approx(np.prod(BOX), rel=0.03)
    assert model.mass == pytest.approx(volume * DENSITY)
    assert model.visual.mesh_file.is_file() and model.visual.texture_file.suffix == ".png"
    assert np.allclose(sorted(model.extent), sorted(BOX), atol=2e-3)
    spec = build_scene_spec(model, with_gripper=False)  # add_object_to_body inside
    mujoco.MjData(spec.compile())
    assert 3 <= len(model.resting_poses) <= CONFIG.poses.max_poses
    assert sum(p.probability for p in model.resting_poses) == pytest.approx(1.0)
    for pose in model.resting_poses:
        # height = the origin's height when the lowest point touches the table
        lowest = np.abs(quat_to_matrix(pose.quat)[2]) @ (np.asarray(BOX) / 2)
        assert pose.height == pytest.approx(lowest, abs=2e-3)
        result = settle(model, pose, seconds=1.0)
        assert result.warnings == 0
        assert result.tilt_deg < 1.0 and result.drift < 2e-3


def test_box_labels_match_analytic_antipodal_grasps(built):
    _, _, model, report, _ = built
    assert model.graspable and report.validated > 0
    assert 0 < report.validated <= report.sampled
    widths = dict(enumerate(BOX))
    for pose in model.resting_poses:
        rotation = quat_to_matrix(pose.quat)
        for label in pose.grasps:
            axis = np.asarray(label.axis)
            k = int(np.argmax(np.abs(axis)))
            assert abs(axis[k]) == pytest.approx(1.0, abs=1e-6)  # perpendicular to two faces
            assert label.opening == pytest.approx(widths[k], abs=1e-4)  # = the box width
            assert label.opening <= 0.085 and widths[k] < 0.085
            assert abs(label.center[k]) < 1e-6  # midway between the faces
            assert abs((rotation @ axis)[2]) < 1e-6  # horizontal in that resting pose
            center_z = (rotation @ np.asarray(label.center))[2] + pose.height
            assert center_z >= fingertip_depth(label.opening) + 0.004  # fingertips clear the table


def test_sampler_never_exceeds_the_stroke_and_respects_the_palm():
    import trimesh

    box = trimesh.creation.box((0.05, 0.09, 0.10))  # y is too wide to grasp
    rng = np.random.default_rng(0)
    labels = sample_antipodal_grasps(
        [(box.vertices, box.faces)], np.eye(3), 0.05, rng, AntipodalConfig(max_candidates=200)
    )
    assert len(labels) > 20
    for label in labels:
        assert abs(label.axis[0]) == pytest.approx(1.0) and label.opening == pytest.approx(0.05)
        # the palm sits 4 cm above the centre and must stay above the 10 cm top
        assert label.center[2] + 0.05 >= 0.10 - 0.040 - 1e-9
    again = sample_antipodal_grasps(
        [(box.vertices, box.faces)],
        np.eye(3),
        0.05,
        np.random.default_rng(0),
        AntipodalConfig(max_candidates=200),
    )
    assert again == labels  # one explicit generator: reproducible


def test_second_build_hits_the_cache_without_coacd(built, monkeypatch):
    folder, cache, model, _, first_seconds = built

    def no_coacd(*args, **kwargs):
        raise AssertionError("CoACD ran on a cached object")

    monkeypatch.setattr(convex_decomposition, "run_coacd", no_coacd)
    start = time.perf_counter()
    again, report = build_object(folder, CONFIG, cache)
    seconds = time.perf_counter() - start
    assert report.cached and again == model
    assert seconds < 0.5 and seconds < first_seconds / 5
    assert len(cache.entries()) == 1
    # other parameters are another entry
    with pytest.raises(AssertionError, match="CoACD ran"):
        build_object(folder, BuildConfig(density=DENSITY, seed=1), cache)


def _assert_no_cache_entry(cache: AssetCache) -> None:
    assert not cache.root.exists() or list(cache.root.iterdir()) == []


def test_corrupt_obj_is_named_and_leaves_no_cache_entry(tmp_path):
    folder = write_textured_box(tmp_path / "objects" / "broken")
    (folder / "textured.obj").write_text("mtllib textured.mtl\nv 1 2\nf 7 8 9\nnot an obj\n")
    cache = AssetCache(tmp_path / "cache")
    with pytest.raises(AssetError, match=r"broken/textured\.obj"):
        build_object(folder, CONFIG, cache)
    _assert_no_cache_entry(cache)


def test_orphaned_temporary_folders_are_removed(built, tmp_path):
    folder = built[0]
    cache = AssetCache(tmp_path / "cache")
    orphan = cache.root / ".tmp-999999999-test_box-abc"  # no such process
    orphan.mkdir(parents=True)
    (orphan / "hull_0.obj").write_text("v 0 0 0\n")
    with pytest.raises(AssetError):
        build_object(
            folder,
            BuildConfig(
                poses=dataclasses.replace(CONFIG.poses, min_probability=2.0),
                max_settle_tilt_deg=-1.0,
            ),
            cache,
        )
    _assert_no_cache_entry(cache)


def test_missing_texture_is_named(tmp_path):
    folder = write_textured_box(tmp_path / "objects" / "untextured")
    (folder / "texture_map.png").unlink()
    cache = AssetCache(tmp_path / "cache")
    with pytest.raises(AssetError, match=r"untextured/texture_map\.png.*not found"):
        build_object(folder, CONFIG, cache)
    _assert_no_cache_entry(cache)


def test_absurd_scale_is_named_and_leaves_no_cache_entry(tmp_path):
    folder = write_textured_box(tmp_path / "objects" / "millimetres", scale=1000.0)
    cache = AssetCache(tmp_path / "cache")
    with pytest.raises(AssetError, match=r"millimetres/textured\.obj: absurd scale: .*110 m"):
        build_object(folder, CONFIG, cache)
    _assert_no_cache_entry(cache)


def test_meta_defaults_without_meta_json(built):
    folder = built[0]
    meta = read_object_meta(folder)
    assert (meta.name, meta.category, meta.mass) == ("test box", "object", None)
    assert read_object_meta(Path("/nonexistent/ycb_006_mustard_bottle")).name == "mustard bottle"


def test_split_file_loads_and_unknown_objects_are_unseen(built):
    _, _, model, _, _ = built
    seen = load_seen_ids(DEFAULT_SPLIT_FILE)
    assert len(seen) == 16
    shared = Path(__file__).resolve().parents[2] / "shared" / "objects"
    if shared.is_dir():
        ids = {p.name for p in shared.iterdir() if p.is_dir()}
        assert seen <= ids and 0.6 <= len(seen) / len(ids) <= 0.8
    objects = ObjectSet("scanned", (model,), seen_ids=seen)  # "test_box" is not named
    assert objects.select("unseen") == (model,) and objects.select("seen") == ()
    with pytest.raises(UnknownNameError, match="Valid choices: all, seen, unseen"):
        objects.select("train")


def test_missing_root_says_how_to_get_objects(tmp_path):
    with pytest.raises(AssetError, match=r"does not exist.*fetch.*LGRASP_OBJECTS"):
        make_scanned_set(root=tmp_path / "nowhere")


def test_scene_with_gripper_compiles_without_warnings(built):
    import mujoco

    model = built[2]
    mj = build_scene_spec(model, with_gripper=True).compile()
    data = mujoco.MjData(mj)
    for _ in range(50):
        mujoco.mj_step(mj, data)
    assert warning_count(data) == 0


SHARED_OBJECTS = Path(__file__).resolve().parents[2] / "shared" / "objects"


@pytest.mark.slow
@pytest.mark.skipif(not SHARED_OBJECTS.is_dir(), reason="needs ../shared/objects")
@pytest.mark.parametrize(
    ("object_id", "graspable"),
    [("ycb_005_tomato_soup_can", True), ("ycb_002_master_chef_can", False)],
)
def test_real_scan_builds_settles_and_gets_labels(tmp_path, object_id, graspable):
    model, report = build_object(SHARED_OBJECTS / object_id, BuildConfig(), AssetCache(tmp_path))
    assert model.graspable == graspable
    assert (report.validated > 0) == graspable
    for pose in model.resting_poses:
        assert settle(model, pose).warnings == 0


def test_prune_removes_only_superseded_entries_of_that_object(tmp_path):
    cache = AssetCache(tmp_path)
    for name in ("ycb_011_banana-aaa", "ycb_011_banana-bbb", "ycb_011_banana_split-ccc"):
        (tmp_path / name).mkdir()
    removed = cache.prune("ycb_011_banana", "aaa")
    assert [p.name for p in removed] == ["ycb_011_banana-bbb"]
    assert [p.name for p in cache.entries()] == ["ycb_011_banana-aaa", "ycb_011_banana_split-ccc"]
