"""Download official YCB ``google_16k`` archives into an object root, with sha256 checks.

``python -m lgrasp_env.objects.scanned.fetch --ids 002_master_chef_can 011_banana --root DIR``
writes ``DIR/ycb_002_master_chef_can/{textured.obj, textured.mtl, texture_map.png}``, the
layout ``make_scanned_set`` reads. The YCB site publishes no checksums, so the sha256 of
every archive is recorded in ``DIR/ycb_sha256.json`` on first download and enforced after
that (and whenever a checksum is given explicitly).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import tarfile
import tempfile
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from lgrasp_env.exceptions import AssetError
from lgrasp_env.objects.scanned.mesh_loading import MESH_FILE, MTL_FILE, TEXTURE_FILE

YCB_BASE_URL = "http://ycb-benchmarks.s3-website-us-east-1.amazonaws.com/data/"
CHECKSUM_FILE = "ycb_sha256.json"
WANTED = (MESH_FILE, MTL_FILE, TEXTURE_FILE)
_ID = re.compile(r"^(?:ycb_)?(\d{3}_[a-z0-9_]+)$")


def ycb_id(object_id: str) -> str:
    """``ycb_002_master_chef_can`` or ``002_master_chef_can`` → ``002_master_chef_can``."""
    match = _ID.match(object_id)
    if match is None:
        raise AssetError(
            f"not a YCB object id: {object_id!r} (expected e.g. '002_master_chef_can')"
        )
    return match.group(1)


def archive_url(object_id: str, base_url: str = YCB_BASE_URL) -> str:
    """Where the official ``google_16k`` archive of ``object_id`` lives."""
    return f"{base_url.rstrip('/')}/google/{ycb_id(object_id)}_google_16k.tgz"


def download(url: str, dest: Path, expected_sha256: str | None, progress: bool = True) -> str:
    """Stream ``url`` to ``dest`` and return its sha256; a mismatch leaves no file."""
    from tqdm import tqdm

    dest.parent.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256()
    fd, tmp_name = tempfile.mkstemp(prefix=".download-", dir=dest.parent)
    tmp = Path(tmp_name)
    try:
        with urllib.request.urlopen(url, timeout=60) as response, os.fdopen(fd, "wb") as out:
            total = int(response.headers.get("Content-Length") or 0) or None
            with tqdm(
                total=total, unit="B", unit_scale=True, desc=Path(url).name, disable=not progress
            ) as bar:
                for block in iter(lambda: response.read(1 << 16), b""):
                    out.write(block)
                    digest.update(block)
                    bar.update(len(block))
        sha = digest.hexdigest()
        if expected_sha256 is not None and sha != expected_sha256.lower():
            raise AssetError(f"{url}: sha256 mismatch: expected {expected_sha256}, got {sha}")
        os.replace(tmp, dest)
        return sha
    except OSError as error:  # urllib's URLError/HTTPError are OSErrors
        raise AssetError(f"{url}: download failed ({error})") from error
    finally:
        tmp.unlink(missing_ok=True)


def extract_google_16k(archive: Path, object_id: str, root: Path) -> Path:
    """Unpack the mesh, material and texture into ``root/ycb_<id>/`` (atomically)."""
    name = ycb_id(object_id)
    target = root / f"ycb_{name}"
    tmp = Path(tempfile.mkdtemp(prefix=f".extract-{name}-", dir=root))
    try:
        with tarfile.open(archive, "r:gz") as tar:
            members = {Path(m.name).name: m for m in tar.getmembers() if _wanted(m, name)}
            missing = [f for f in WANTED if f not in members]
            if missing:
                raise AssetError(f"{archive}: no {name}/google_16k/{missing[0]} in the archive")
            for filename, member in members.items():
                source = tar.extractfile(member)
                assert source is not None
                with source, (tmp / filename).open("wb") as out:
                    shutil.copyfileobj(source, out)
        if target.exists():
            shutil.rmtree(target)
        os.replace(tmp, target)
        return target
    except tarfile.TarError as error:
        raise AssetError(f"{archive}: not a readable .tgz archive ({error})") from error
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _wanted(member: tarfile.TarInfo, name: str) -> bool:
    # Only plain files at <id>/google_16k/<file>; anything else (links, ../) is ignored.
    parts = Path(member.name).parts
    return member.isfile() and parts[-3:-1] == (name, "google_16k") and parts[-1] in WANTED


def fetch_objects(
    ids: list[str] | tuple[str, ...],
    root: Path,
    base_url: str = YCB_BASE_URL,
    checksums: dict[str, str] | None = None,
    progress: bool = True,
) -> list[Path]:
    """Download and unpack each id; checksums (given or recorded) are enforced."""
    root.mkdir(parents=True, exist_ok=True)
    record_path = root / CHECKSUM_FILE
    recorded = json.loads(record_path.read_text()) if record_path.is_file() else {}
    expected = {**recorded, **{ycb_id(k): v for k, v in (checksums or {}).items()}}
    folders = []
    for object_id in ids:
        name = ycb_id(object_id)
        with tempfile.TemporaryDirectory(dir=root, prefix=".fetch-") as scratch:
            archive = Path(scratch) / f"{name}_google_16k.tgz"
            sha = download(archive_url(name, base_url), archive, expected.get(name), progress)
            folders.append(extract_google_16k(archive, name, root))
        recorded[name] = sha
        record_path.write_text(json.dumps(recorded, indent=1, sort_keys=True))
    return folders


@dataclass(frozen=True)
class Args:
    """Download official YCB google_16k objects into a scanned-object root."""

    ids: tuple[str, ...]
    """YCB ids, e.g. 002_master_chef_can 011_banana."""
    root: Path
    """Object root to write into (then set LGRASP_OBJECTS to it)."""
    base_url: str = YCB_BASE_URL
    """Mirror of the YCB data folder."""
    sha256: tuple[str, ...] = ()
    """Expected checksums as ID=HEX (optional; recorded ones are always enforced)."""


def main(args: Args) -> None:
    checksums = dict(item.split("=", 1) for item in args.sha256)
    for folder in fetch_objects(args.ids, args.root, args.base_url, checksums):
        print(folder)


if __name__ == "__main__":
    import tyro

    main(tyro.cli(Args, prog="python -m lgrasp_env.objects.scanned.fetch"))
