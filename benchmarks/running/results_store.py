"""Crash-safe per-episode results: one JSON line per episode in ``DIR/episodes.jsonl``.

Every record is flushed and fsync'ed as soon as its episode ends, so a run killed at any
point (even ``kill -9``) loses at most the line being written. Reopening the store reads the
finished episodes back, drops a truncated last line, and lets the runner skip what is done.
``finalize()`` rewrites the file in canonical key order, so an interrupted and resumed run
leaves the same file as an uninterrupted one (timings aside). An open store holds the folder's
``OutputLock``: a second writer is refused (``OutputInUseError`` naming the holder) instead of
the two rewriting each other's records away.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from benchmarks.running.episode_runner import RETRIED_ON_RESUME
from benchmarks.running.output_lock import OutputInUseError, OutputLock  # noqa: F401  (re-exported)
from lgrasp_env.exceptions import LGraspError

EPISODES_FILE = "episodes.jsonl"
KEY_FIELDS = (
    "env_id", "object_set", "object_split", "policy", "seed",
    "variant", "max_attempts", "verdict_mode",
)  # fmt: skip
EpisodeKey = tuple[str, str, str, str, int, str, int, str]
# Fields later versions added to the records (``aimed_object``: 2026-12-22). A record written
# before one lacks it, so it is compared only where both records have it: a run resumed or
# replayed by newer code differs from its older records in version, not in outcome.
ADDED_FIELDS = ("aimed_object",)


def differing_fields(
    a: dict[str, Any], b: dict[str, Any], ignored: Iterable[str] = ("timings",)
) -> list[str]:
    """Fields where records ``a`` and ``b`` differ, ``ignored`` aside and ``ADDED_FIELDS``
    only where both have them."""
    keys = set(a) | set(b)
    keys -= set(ignored) | {k for k in ADDED_FIELDS if k not in a or k not in b}
    return sorted(k for k in keys if a.get(k) != b.get(k))


class CorruptResultsError(LGraspError):
    """``episodes.jsonl`` has an unreadable line that is not the (possibly torn) last one."""


def record_key(record: dict[str, Any]) -> EpisodeKey:
    """The identity of an episode: env, object set and split, policy label, seed, and its
    variant, attempts allowed and verdict (records from before those existed are nominal,
    one attempt, standard verdict, so older runs resume and read unchanged)."""
    return (
        str(record["env_id"]),
        str(record.get("object_set", "")),
        str(record.get("object_split", "")),
        str(record["policy"]),
        int(record["seed"]),
        str(record.get("variant", "nominal")),
        int(record.get("max_attempts", 1)),
        str(record.get("verdict_mode", "standard")),
    )


NOMINAL_KEY_SUFFIX = ("nominal", 1, "standard")  # variant, max_attempts, verdict_mode


def full_key(key: tuple) -> EpisodeKey:
    """A key as ``record_key`` gives it; a five-field key (env, set, split, policy, seed,
    as before the variants) names the nominal, one-attempt, standard-verdict episode."""
    return tuple(key) + NOMINAL_KEY_SUFFIX if len(key) == 5 else tuple(key)  # type: ignore[return-value]


def is_retried(record: dict[str, Any]) -> bool:
    """Whether a resumed run runs this episode again (an outage or env failure, not a result)."""
    return record.get("failure_reason") in RETRIED_ON_RESUME


class ResultsStore:
    """Append-only episode records keyed by ``record_key``; the first record of a key wins,
    unless it is one a resume retries (``env_error``, ``policy_unavailable``): a later record
    then replaces it, and until one does, the key counts as not done."""

    def __init__(self, out_dir: str | os.PathLike[str]):
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.lock = OutputLock(self.out_dir)  # before reading: a live writer may be mid-line
        self.path = self.out_dir / EPISODES_FILE
        self._records: dict[EpisodeKey, dict[str, Any]] = {}
        self.dropped_partial_line = False
        try:
            self._load()
            self._file = self.path.open("a", encoding="utf-8")
        except BaseException:
            self.lock.release()
            raise

    def _load(self) -> None:
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        good_end = 0
        lines = data.split(b"\n")
        for index, raw in enumerate(lines):
            is_last = index == len(lines) - 1
            if is_last and raw == b"":
                break  # the file ends with a newline: nothing after it
            try:
                record = json.loads(raw)
                complete = not is_last  # a last line without its newline may be torn
            except json.JSONDecodeError:
                record, complete = None, False
            if record is None or not complete:
                if not is_last:
                    raise CorruptResultsError(
                        f"{self.path}: line {index + 1} is not valid JSON and is not the last "
                        f"line, so it is not an interrupted write: {raw[:80]!r}. Remove or fix it."
                    )
                self.dropped_partial_line = True
                break
            key = record_key(record)
            if key not in self._records or is_retried(self._records[key]):
                self._records[key] = record
            good_end += len(raw) + 1
        if good_end != len(data):
            # Cut the torn tail so the next append starts on a fresh line.
            with self.path.open("r+b") as f:
                f.truncate(good_end)
                f.flush()
                os.fsync(f.fileno())

    def __contains__(self, key: EpisodeKey) -> bool:
        """Done: a record exists and is not one a resume retries."""
        key = full_key(key)
        return key in self._records and not is_retried(self._records[key])

    def __len__(self) -> int:
        return len(self._records)

    def records(self) -> list[dict[str, Any]]:
        """All records in canonical key order."""
        return [self._records[k] for k in sorted(self._records)]

    def missing(self, keys: Iterable[EpisodeKey]) -> list[EpisodeKey]:
        """The keys without a final record, in the order given."""
        return [k for k in keys if k not in self]

    def append(self, record: dict[str, Any]) -> bool:
        """Write one record durably; returns False (writing nothing) for a done key."""
        key = record_key(record)
        if key in self:
            return False
        line = json.dumps(record, sort_keys=True, allow_nan=True, separators=(",", ":"))
        self._file.write(line + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())
        self._records[key] = record
        return True

    def finalize(self) -> None:
        """Rewrite the file in canonical order, atomically (write a temp file, then rename)."""
        self._file.close()
        tmp = self.path.with_suffix(".jsonl.tmp")
        with tmp.open("w", encoding="utf-8") as f:
            for record in self.records():
                f.write(json.dumps(record, sort_keys=True, separators=(",", ":")) + "\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)
        self._file = self.path.open("a", encoding="utf-8")

    def close(self) -> None:
        self._file.close()
        self.lock.release()

    def __enter__(self) -> ResultsStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_records(path: str | os.PathLike[str]) -> Iterator[dict[str, Any]]:
    """Iterate the complete records of an ``episodes.jsonl`` (a torn last line is skipped)."""
    with Path(path).open(encoding="utf-8") as f:
        for line in f:
            if not line.endswith("\n"):
                return
            yield json.loads(line)
