"""A resumed run refuses to mix two policies under one label: run.json records the file
behind each label, and a label whose file changed (a retrained default, an overwritten
checkpoint, an edited policy file) stops the resume with one line."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import policies
from benchmarks.running.policy_files import check_unchanged, policy_files
from benchmarks.running.policy_loading import spec_file
from lgrasp_env.cli_errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent


def test_each_spec_form_names_its_file_or_none():
    assert spec_file("graspmamba") == policies.checkpoint_path("graspmamba")
    assert spec_file("graspmamba-depth-long") == policies.checkpoint_path("graspmamba")
    assert spec_file("graspmamba-rgb") != spec_file("graspmamba")
    assert spec_file("runs/x/best.pt") == Path("runs/x/best.pt")
    assert spec_file("some/dir/my_policy.py:MyPolicy") == Path("some/dir/my_policy.py")
    for no_file in ("oracle", "random", "my_package.my_module:MyPolicy", "tcp://127.0.0.1:5555"):
        assert spec_file(no_file) is None, no_file


def _folder(tmp_path: Path, recorded: dict, labels_with_records: list[str]) -> Path:
    out = tmp_path / "out"
    out.mkdir(parents=True)
    (out / "run.json").write_text(json.dumps({"policy_files": recorded}))
    lines = [json.dumps({"policy": label, "seed": 0}) for label in labels_with_records]
    (out / "episodes.jsonl").write_text("".join(line + "\n" for line in lines) + '{"torn')
    return out


def test_a_label_whose_file_changed_is_refused_and_the_others_pass(tmp_path: Path):
    old = {"file": "a.pt", "sha256": "a" * 64}
    out = _folder(tmp_path, {"a.pt": old, "b.pt": old}, ["a.pt", "b.pt"])
    check_unchanged(out, {"a.pt": old, "b.pt": old})  # nothing changed
    check_unchanged(out, {"a.pt": old, "c.pt": {"file": "c.pt", "sha256": "c" * 64}})
    with pytest.raises(ConfigError, match=r"'b.pt' were run with a.pt \(sha256 aaaaaaaaaaaa…\)"):
        check_unchanged(out, {"a.pt": old, "b.pt": {"file": "b.pt", "sha256": "b" * 64}})


def test_no_records_or_no_recorded_files_cannot_conflict(tmp_path: Path):
    new = {"x.pt": {"file": "x.pt", "sha256": "b" * 64}}
    # Recorded with another file, but no episode of it was written: nothing to mix.
    check_unchanged(_folder(tmp_path / "1", {"x.pt": {"sha256": "a" * 64}}, []), new)
    # A header from before the field: nothing to compare with.
    check_unchanged(_folder(tmp_path / "2", {}, ["x.pt"]), new)


def test_policy_files_hashes_the_file_behind_each_label(tmp_path: Path):
    source = tmp_path / "p.py"
    source.write_text("class P: ...\n")
    files = policy_files([f"{source}:P", "oracle", str(tmp_path / "missing.pt")])
    assert files == {
        f"{source}:P": {
            "file": str(source),
            "sha256": hashlib.sha256(source.read_bytes()).hexdigest(),
        }
    }


def test_resuming_after_the_policy_file_changed_stops_with_one_line(tmp_path: Path):
    source = tmp_path / "my_policy.py"
    shutil.copy(ROOT / "examples" / "my_policy.py", source)
    label, out = f"{source}:MyPolicy", tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))

    def run(episodes: int) -> subprocess.CompletedProcess:
        command = [sys.executable, "-m", "benchmarks.run", "--policies", label,
                   "--envs", "LangGrasp-Single-v0", "--episodes", str(episodes),
                   "--verify", "0", "--no-gallery", "--out", str(out)]  # fmt: skip
        return subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True)

    first = run(1)
    assert first.returncode == 0, first.stderr[-2000:]
    recorded = json.loads((out / "run.json").read_text())["policy_files"]
    assert recorded[label]["sha256"] == hashlib.sha256(source.read_bytes()).hexdigest()
    sha = recorded[label]["sha256"][:12]
    assert (
        f"policy files (sha256): {label} = my_policy.py {sha}" in (out / "summary.md").read_text()
    )

    source.write_text(source.read_text() + "\n# edited after the first run\n")
    second = run(2)
    assert second.returncode == 2 and "Traceback" not in second.stderr
    assert "now loads" in second.stderr and "give --out a new folder" in second.stderr
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 1  # nothing was added


def test_a_checkpoint_run_decoded_at_the_peak_is_not_resumed_with_the_region_centre(
    tmp_path: Path,
):
    from policies.learned_policy import DEFAULT_CENTRE

    checkpoint = tmp_path / "best.pt"
    checkpoint.write_bytes(b"weights")
    now = policy_files([str(checkpoint)])
    assert now[str(checkpoint)]["decode_centre"] == DEFAULT_CENTRE == "region"
    same_file = {k: v for k, v in now[str(checkpoint)].items() if k != "decode_centre"}
    # A header from before the decode was recorded: its episodes were read at the peak.
    out = _folder(tmp_path / "old", {str(checkpoint): same_file}, [str(checkpoint)])
    with pytest.raises(ConfigError, match=r"decode centre 'peak', but it now uses 'region'"):
        check_unchanged(out, now)
    # Recorded with the current decode: resumes.
    check_unchanged(_folder(tmp_path / "new", now, [str(checkpoint)]), now)


def test_an_at_centre_suffix_picks_the_reading_and_is_its_own_label(tmp_path: Path):
    from benchmarks.running.policy_loading import load_policy, split_decode
    from lgrasp_env.exceptions import UnknownNameError

    assert split_decode("graspmamba@peak") == ("graspmamba", "peak")
    assert split_decode("runs/x/best.pt@region") == ("runs/x/best.pt", "region")
    for whole in ("graspmamba", "tcp://me@host:5555", "pkg.mod:Cls@x", "dir@2/my.py:P"):
        assert split_decode(whole) == (whole, None)
    assert spec_file("graspmamba@peak") == policies.checkpoint_path("graspmamba")
    files = policy_files(["graspmamba@peak", "graspmamba"])
    assert files["graspmamba@peak"]["decode_centre"] == "peak"
    assert files["graspmamba"]["decode_centre"] == "region"
    assert files["graspmamba@peak"]["sha256"] == files["graspmamba"]["sha256"]
    assert load_policy("ggcnn@peak").decode.centre == "peak"
    assert load_policy("ggcnn").decode.centre == "region"
    with pytest.raises(UnknownNameError, match=r"decode centre.*'middle'.*peak.*region"):
        load_policy("ggcnn@middle")


def test_a_sampling_policy_refuses_a_peak_reading():
    from benchmarks.running.policy_loading import load_policy

    with pytest.raises(ValueError, match=r"samples its grasps .* no quality map"):
        load_policy("lgd@peak")
