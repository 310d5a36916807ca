"""YCB fetch code against a loopback HTTP server serving a fixture archive (no other network)."""

from __future__ import annotations

import functools
import hashlib
import http.server
import io
import json
import tarfile
import threading
from pathlib import Path

import pytest

from lgrasp_env.exceptions import AssetError
from lgrasp_env.objects.scanned.fetch import (
    CHECKSUM_FILE,
    archive_url,
    fetch_objects,
    ycb_id,
)

FILES = {
    "textured.obj": b"mtllib textured.mtl\nv 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n",
    "textured.mtl": b"newmtl m\nmap_Kd texture_map.png\n",
    "texture_map.png": b"\x89PNG\r\n\x1a\nnot really an image",
}


def make_archive(path: Path, name: str, evil: bool = False) -> str:
    """A google_16k style .tgz (plus unrelated files); returns its sha256."""
    with tarfile.open(path, "w:gz") as tar:
        for filename, data in {**FILES, "kinbody.xml": b"<x/>"}.items():
            info = tarfile.TarInfo(f"{name}/google_16k/{filename}")
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
        if evil:  # a member trying to escape the root must be ignored
            info = tarfile.TarInfo(f"../{name}/google_16k/textured.obj")
            info.size = 4
            tar.addfile(info, io.BytesIO(b"evil"))
    return hashlib.sha256(path.read_bytes()).hexdigest()


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):  # keep pytest output clean
        pass


@pytest.fixture
def server(tmp_path):
    served = tmp_path / "served"
    (served / "data" / "google").mkdir(parents=True)
    handler = functools.partial(QuietHandler, directory=str(served))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield served / "data" / "google", f"http://127.0.0.1:{httpd.server_address[1]}/data/"
    httpd.shutdown()
    httpd.server_close()


def test_official_url_and_id_forms():
    assert archive_url("ycb_002_master_chef_can") == (
        "http://ycb-benchmarks.s3-website-us-east-1.amazonaws.com/data/google/"
        "002_master_chef_can_google_16k.tgz"
    )
    assert ycb_id("011_banana") == "011_banana"
    with pytest.raises(AssetError, match="not a YCB object id: 'banana'"):
        ycb_id("banana")


def test_fetch_unpacks_layout_and_records_checksum(server, tmp_path):
    folder, base_url = server
    sha = make_archive(folder / "002_master_chef_can_google_16k.tgz", "002_master_chef_can")
    root = tmp_path / "objects"
    (out,) = fetch_objects(["002_master_chef_can"], root, base_url=base_url, progress=False)
    assert out == root / "ycb_002_master_chef_can"
    assert {p.name: p.read_bytes() for p in out.iterdir()} == FILES
    assert json.loads((root / CHECKSUM_FILE).read_text()) == {"002_master_chef_can": sha}
    assert {p.name for p in root.iterdir()} == {CHECKSUM_FILE, "ycb_002_master_chef_can"}


def test_checksum_mismatch_fails_and_leaves_nothing(server, tmp_path):
    folder, base_url = server
    make_archive(folder / "011_banana_google_16k.tgz", "011_banana")
    root = tmp_path / "objects"
    with pytest.raises(
        AssetError, match=r"011_banana_google_16k\.tgz: sha256 mismatch: expected 0{64}"
    ):
        fetch_objects(
            ["011_banana"], root, base_url, checksums={"011_banana": "0" * 64}, progress=False
        )
    assert list(root.iterdir()) == []


def test_recorded_checksum_is_enforced_on_refetch(server, tmp_path):
    folder, base_url = server
    archive = folder / "011_banana_google_16k.tgz"
    make_archive(archive, "011_banana")
    root = tmp_path / "objects"
    fetch_objects(["011_banana"], root, base_url, progress=False)
    make_archive(archive, "011_banana", evil=True)  # the server now serves different bytes
    with pytest.raises(AssetError, match="sha256 mismatch"):
        fetch_objects(["011_banana"], root, base_url, progress=False)
    assert (root / "ycb_011_banana" / "textured.obj").read_bytes() == FILES["textured.obj"]


def test_missing_archive_names_the_url(server, tmp_path):
    _, base_url = server
    with pytest.raises(
        AssetError, match=r"/google/999_nothing_google_16k\.tgz: download failed.*404"
    ):
        fetch_objects(["999_nothing"], tmp_path / "objects", base_url, progress=False)
    assert list((tmp_path / "objects").iterdir()) == []


def test_archive_without_mesh_is_an_error(server, tmp_path):
    folder, base_url = server
    with tarfile.open(folder / "012_strawberry_google_16k.tgz", "w:gz") as tar:
        info = tarfile.TarInfo("012_strawberry/google_16k/textured.mtl")
        info.size = 1
        tar.addfile(info, io.BytesIO(b"x"))
    with pytest.raises(AssetError, match=r"no 012_strawberry/google_16k/textured\.obj"):
        fetch_objects(["012_strawberry"], tmp_path / "objects", base_url, progress=False)
    assert list((tmp_path / "objects").iterdir()) == []
