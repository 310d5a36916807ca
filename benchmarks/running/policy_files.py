"""Which file each policy label of a run loaded, so that a resumed run never mixes two policies.

A label is the spec string, and what a spec loads can change under it: a registered name's
committed checkpoint is replaced when the defaults are retrained (``graspmamba`` moved from
the RGB to the RGB-D model on 2026-12-22), a ``runs/x/best.pt`` is overwritten by the next
training, a ``my_policy.py:MyPolicy`` is edited. ``policy_files`` hashes the file behind each
label (a checkpoint, or the ``.py`` of a file spec); ``run.json`` keeps it under
``policy_files``, and ``check_unchanged`` refuses to resume a folder whose episodes of a
label were made with another file. Specs whose code is not one file (module and entry-point
specs, servers, ``oracle`` and ``random``) have no entry: the run header's git commit is what
pins them.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from benchmarks.running.policy_loading import spec_file, split_decode
from lgrasp_env.cli_errors import ConfigError
from policies.checkpoint_file import file_sha256

# What a checkpoint's policy decodes its maps with: the file alone does not say, and the
# learned policies moved from the peak to the region centre on 2026-12-22 with the same files.
# Headers from before have no such entry: their episodes were read at the peak.
DECODE_KEY = "decode_centre"
DECODE_BEFORE = "peak"


def policy_files(labels: Iterable[str]) -> dict[str, dict[str, str]]:
    """``{label: {"file": path, "sha256": hex}}`` for every label backed by one file, plus
    ``decode_centre`` for a checkpoint (its ``@centre``, else ``learned_policy.DEFAULT_CENTRE``)."""
    from policies.learned_policy import DEFAULT_CENTRE

    files = {}
    for label in labels:
        path = spec_file(label)
        if path is not None and path.is_file():
            files[label] = {"file": str(path), "sha256": file_sha256(path)}
            if path.suffix == ".pt":
                files[label][DECODE_KEY] = split_decode(label)[1] or DEFAULT_CENTRE
    return files


def labels_with_records(episodes_jsonl: Path) -> set[str]:
    """The policy labels that have at least one record in a results file (a torn or
    unreadable line is skipped: the results store reports those itself)."""
    labels: set[str] = set()
    if not episodes_jsonl.is_file():
        return labels
    with episodes_jsonl.open("rb") as f:
        for raw in f:
            try:
                record = json.loads(raw)
            except json.JSONDecodeError:
                continue
            if isinstance(record, dict) and isinstance(record.get("policy"), str):
                labels.add(record["policy"])
    return labels


def recorded_policy_files(run_json: Path) -> dict[str, dict[str, Any]]:
    """The ``policy_files`` an earlier run header recorded ({} for a header from before the
    field existed, or none)."""
    if not run_json.is_file():
        return {}
    try:
        header = json.loads(run_json.read_text())
    except json.JSONDecodeError:
        return {}
    files = header.get("policy_files") if isinstance(header, dict) else None
    return files if isinstance(files, dict) else {}


def check_unchanged(out: Path, current: dict[str, dict[str, str]]) -> None:
    """Refuse to resume ``out`` if a label with episodes there now loads a different file
    than the one its episodes were made with (one line: the label, both hashes, what to do)."""
    recorded = recorded_policy_files(out / "run.json")
    if not recorded:
        return
    for label in sorted(labels_with_records(out / "episodes.jsonl")):
        before, now = recorded.get(label), current.get(label)
        if before is None or now is None:
            continue
        decoded, decodes = before.get(DECODE_KEY, DECODE_BEFORE), now.get(DECODE_KEY)
        if decodes is not None and decoded != decodes:
            raise ConfigError(
                f"--out {out}: its episodes of policy {label!r} read each grasp with decode "
                f"centre {decoded!r}, but it now uses {decodes!r} (learned policies read at "
                "the region centre since 2026-12-22; NAME@peak is the old reading): the same "
                "checkpoint, another policy. Give --out a new folder, or move the old one "
                "aside."
            )
        if before.get("sha256") == now["sha256"]:
            continue
        raise ConfigError(
            f"--out {out}: its episodes of policy {label!r} were run with {before.get('file')} "
            f"(sha256 {str(before.get('sha256'))[:12]}…), but {label!r} now loads "
            f"{now['file']} (sha256 {now['sha256'][:12]}…): a retrained default, an "
            "overwritten checkpoint or an edited policy file. Results of two policies must "
            "not share a label: give --out a new folder, or move the old one aside."
        )
