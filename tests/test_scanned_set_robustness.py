"""One bad scanned object costs only itself (skipped with a warning naming it, or an error in
strict mode); a broken texture is named by its real path; cache entries are world-readable."""

from __future__ import annotations

import stat
import warnings
from pathlib import Path

import pytest

from lgrasp_env.exceptions import AssetError
from lgrasp_env.objects.scanned.asset_cache import AssetCache
from lgrasp_env.objects.scanned.build_cli import Args, main
from lgrasp_env.objects.scanned.object_builder import build_object
from lgrasp_env.objects.scanned.scanned_set import BadObjectWarning, make_scanned_set
from tests.test_scanned_pipeline import CONFIG, write_textured_box


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("objects")
    write_textured_box(root / "good_box")
    broken = write_textured_box(root / "broken_box")
    (broken / "textured.obj").write_text("mtllib textured.mtl\nv 1 2\nf 7 8 9\n")
    return root


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("cache")


def test_a_broken_object_is_skipped_with_a_warning_naming_it(root, cache_dir, monkeypatch):
    monkeypatch.delenv("LGRASP_STRICT_OBJECTS", raising=False)
    with pytest.warns(
        BadObjectWarning, match=r"skipping scanned object broken_box .*textured\.obj"
    ):
        objects = make_scanned_set(root, cache_dir=cache_dir, workers=2, progress=False,
                                   config=CONFIG)  # fmt: skip
    assert [o.id for o in objects.objects] == ["good_box"]
    entry = AssetCache(cache_dir).entries()[0]
    # Readable by other users of a shared cache (mkdtemp alone would leave it 0700).
    assert stat.S_IMODE(entry.stat().st_mode) == 0o755


def test_strict_mode_raises_naming_the_object(root, cache_dir, monkeypatch):
    with pytest.raises(AssetError, match=r"broken_box/textured\.obj"):
        make_scanned_set(root, cache_dir=cache_dir, workers=1, progress=False, config=CONFIG,
                         strict=True)  # fmt: skip
    monkeypatch.setenv("LGRASP_STRICT_OBJECTS", "1")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(AssetError, match=r"broken_box/textured\.obj"):
            make_scanned_set(root, cache_dir=cache_dir, workers=1, progress=False, config=CONFIG)


def test_build_cli_builds_the_rest_and_exits_1(root, cache_dir, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(Args(root=root, cache_dir=cache_dir, workers=1, build=CONFIG))
    assert exit_info.value.code == 1
    captured = capsys.readouterr()
    assert "broken_box" in captured.err and "FAILED" in captured.err
    assert "good_box" in captured.out


def test_garbage_texture_names_the_real_file(tmp_path):
    folder = write_textured_box(tmp_path / "objects" / "garbage_texture")
    (folder / "texture_map.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage" * 100)
    cache = AssetCache(tmp_path / "cache")
    with pytest.raises(AssetError) as error:
        build_object(folder, CONFIG, cache)
    message = str(error.value)
    assert message.startswith(f"{folder / 'texture_map.png'}: texture is not a PNG")
    assert ".tmp-" not in message
    assert cache.entries() == []
