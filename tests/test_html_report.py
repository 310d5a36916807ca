"""report.html: self-contained, the same tables as summary.md, a gallery whose videos play in a
real headless Chromium, and ``python -m benchmarks.report OUT`` rebuilding the same report."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks.reporting.headless_chromium import HeadlessChromium, find_chromium
from benchmarks.reporting.report_gallery import outcome_of, replayable, select_gallery
from benchmarks.reporting.screenshot_report import PLAY_FIRST_VIDEO
from benchmarks.run import RunConfig, run
from benchmarks.running.results_store import read_records

ROOT = Path(__file__).resolve().parent.parent
POLICIES = ("oracle", "random")
ENVS = ("LangGrasp-Single-v0",)


@pytest.fixture(scope="module")
def report_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real run: 2 policies x 1 episode, the gallery re-simulates each outcome once."""
    out = tmp_path_factory.mktemp("report-run")
    run(RunConfig(policies=POLICIES, envs=ENVS, episodes=1, seed=0, out=out, workers=1,
                  verify=0, quiet=True, gallery=1))  # fmt: skip
    return out


def _records(policy: str, seeds: range, outcome: str = "missed", **extra) -> list[dict]:
    return [
        {"policy": policy, "env_id": ENVS[0], "seed": s, "success": outcome == "success",
         "failure_reason": None if outcome == "success" else outcome, "objects": [{}], **extra}
        for s in seeds
    ]  # fmt: skip


def test_gallery_takes_the_first_episodes_of_each_outcome_per_policy() -> None:
    records = [
        *_records("a", range(5, 8), "missed"),
        *_records("a", range(0, 2), "slipped"),
        *_records("a", range(3, 5), "success"),
        *_records("a", range(10, 12), "missed", variant="prompt_swap"),  # not replayable
        *_records("a", range(12, 14), "missed", attempts=3),  # needs its attempts replayed
        *_records("b", range(0, 3), "collision"),
    ]
    assert not replayable(records[-4]) and replayable(records[0])
    chosen = select_gallery(records, 2, ["a", "b"], list(ENVS))
    # Successes first, then the most frequent failure; per outcome the lowest seeds.
    assert [(r["policy"], outcome_of(r), r["seed"]) for r in chosen] == [
        ("a", "success", 3), ("a", "success", 4), ("a", "missed", 5), ("a", "missed", 6),
        ("a", "slipped", 0), ("a", "slipped", 1), ("b", "collision", 0), ("b", "collision", 1),
    ]  # fmt: skip
    assert len(select_gallery(records, 1, ["b"], list(ENVS))) == 1


def _ffmpeg() -> str | None:
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        return None


def test_report_html_is_self_contained_with_browser_playable_videos(report_run: Path) -> None:
    page = (report_run / "report.html").read_text()
    assert not re.search(r'(src|href)="(https?:)?//', page)  # nothing from the network
    images = re.findall(r'<img [^>]*src="([^"]+)"', page)
    assert images and all(src.startswith("data:image/") for src in images)
    videos = re.findall(r'<video [^>]*src="([^"]+)"', page)
    records = list(read_records(report_run / "episodes.jsonl"))
    moved = [r for r in records if r["failure_reason"] not in ("invalid_grasp", "policy_error")]
    assert len(videos) == len(moved) >= 1
    assert page.count('<figure class="episode"') == len(records)  # one outcome per policy here
    ffmpeg = _ffmpeg()
    for video in videos:
        assert video.startswith("report_media/") and (report_run / video).stat().st_size > 10_000
        if ffmpeg:
            probe = subprocess.run([ffmpeg, "-hide_banner", "-i", str(report_run / video)],
                                   capture_output=True, text=True)  # fmt: skip
            stream = next(line for line in probe.stderr.splitlines() if "Video:" in line)
            assert "h264" in stream and "yuv420p" in stream, stream
            width, height = map(int, re.search(r" (\d{3,4})x(\d{3,4})", stream).groups())
            assert width >= 2 * 480 and height >= 480  # observation | 480x480 third-person view


def _env() -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.setdefault("MUJOCO_GL", "egl")
    return env


def test_report_cli_rebuilds_the_same_summary_and_reuses_videos(report_run: Path) -> None:
    summary = (report_run / "summary.md").read_text()
    media = sorted((report_run / "report_media").iterdir())
    stamps = [p.stat().st_mtime_ns for p in media]
    (report_run / "summary.md").unlink()
    (report_run / "report.html").unlink()
    result = subprocess.run([sys.executable, "-m", "benchmarks.report", str(report_run), "--quiet"],
                            cwd=ROOT, env=_env(), capture_output=True, text=True)  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    assert (report_run / "summary.md").read_text() == summary
    assert (report_run / "report.html").exists()
    assert [p.stat().st_mtime_ns for p in media] == stamps  # reused, not re-rendered

    missing = subprocess.run([sys.executable, "-m", "benchmarks.report", str(report_run / "nope")],
                             cwd=ROOT, env=_env(), capture_output=True, text=True)  # fmt: skip
    assert missing.returncode == 2
    assert missing.stderr.strip().splitlines() == [
        f"python -m benchmarks.report: error: OUT {report_run / 'nope'}: no run.json "
        "(is it a benchmarks.run folder?)"
    ]


def test_gallery_in_two_processes_matches_the_serial_one(report_run: Path) -> None:
    """The run's gallery was rendered serially; rebuilt in 2 processes, with one video to
    re-simulate, the page and that video come out byte for byte the same."""
    page = (report_run / "report.html").read_bytes()
    videos = sorted((report_run / "report_media").glob("*.mp4"))
    assert videos
    first = videos[0].read_bytes()
    videos[0].unlink()
    (report_run / "report.html").unlink()
    result = subprocess.run(
        [sys.executable, "-m", "benchmarks.report", str(report_run), "--quiet", "--workers", "2"],
        cwd=ROOT, env=_env(), capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    assert videos[0].read_bytes() == first
    assert (report_run / "report.html").read_bytes() == page

    bad = subprocess.run(
        [sys.executable, "-m", "benchmarks.report", str(report_run), "--workers", "-1"],
        cwd=ROOT, env=_env(), capture_output=True, text=True,
    )  # fmt: skip
    assert bad.returncode == 2
    assert "--workers must be >= 0, 0 = one per CPU core (got -1)" in bad.stderr


def _markdown_tables(text: str) -> list[tuple[str, list[list[str]]]]:
    """Each ``## title`` with its table rows (header first), markup removed."""
    tables: list[tuple[str, list[list[str]]]] = []
    for line in text.splitlines():
        if line.startswith("## "):
            tables.append((line[3:], []))
        elif line.startswith("|") and not line.startswith("|---") and tables:
            cells = re.split(r"(?<!\\) \| ", line.strip()[2:-2])
            tables[-1][1].append([c.replace("**", "").replace("\\|", "|") for c in cells])
    return tables


DOM_TABLES = """Array.from(document.querySelectorAll("section.table")).map((s) => [
  s.querySelector("h2").textContent,
  Array.from(s.querySelectorAll("tr")).map((tr) =>
    Array.from(tr.children).map((cell) => cell.textContent)),
])"""

needs_chromium = pytest.mark.skipif(
    find_chromium() is None,
    reason="Chromium is not installed (Debian: apt-get install chromium; .ci/run installs it)",
)


@needs_chromium
def test_report_in_headless_chromium(report_run: Path) -> None:
    with HeadlessChromium() as browser:
        browser.open((report_run / "report.html").resolve().as_uri())
        tables = browser.evaluate(DOM_TABLES)
        played = browser.evaluate(PLAY_FIRST_VIDEO)
        assert browser.errors == []  # no console errors, exceptions or failed loads
    expected = _markdown_tables((report_run / "summary.md").read_text())
    assert len(expected) >= 7  # success, failures, paired, four breakdowns
    assert [(title, rows) for title, rows in tables] == expected
    assert played is not None and played["error"] is None
    assert played["currentTime"] > 0 and played["readyState"] >= 2, played
