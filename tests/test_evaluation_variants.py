"""The runner's evaluation variants on the real envs: prompt swap (same images, another
object named), the shake verdict, attempts, the randomised twin, their records and tables."""

from __future__ import annotations

import functools
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from benchmarks.reporting.variant_tables import variant_sections
from benchmarks.run import RunConfig, prepare, run
from benchmarks.running.episode_runner import EpisodeRunner, EpisodeTask
from benchmarks.running.results_store import read_records
from lgrasp_env.cli_errors import ConfigError
from lgrasp_env.envs import shake_verdict as sv
from lgrasp_env.exceptions import EnvArgumentError, UnknownNameError
from policies.oracle_policy import OraclePolicy

CLUTTERED = "LangGrasp-Cluttered-v0"


def test_swap_keeps_the_images_and_names_another_object(cluttered_env) -> None:
    from benchmarks.running.episode_variants import swap_target

    obs, info = cluttered_env.reset(seed=3)
    other = swap_target(cluttered_env, 3)
    assert other is not None and other != info["target_instance"]
    swapped, swapped_info = cluttered_env.reset(seed=3, options={"target": other})
    assert np.array_equal(obs["rgb"], swapped["rgb"])
    assert np.array_equal(obs["depth"], swapped["depth"])
    assert swapped_info["objects"] == info["objects"]
    assert swapped_info["target_instance"] == other != info["target_instance"]
    assert swapped["instruction"] != obs["instruction"]
    # The suite's generator named it: the expression resolves to that object alone.
    base = cluttered_env.unwrapped
    assert base.instruction.expression.text in swapped["instruction"]
    # The same request gives the same instruction (a function of seed and name).
    again, _ = cluttered_env.reset(seed=3, options={"target": other})
    assert again["instruction"] == swapped["instruction"]


def test_bad_reset_options_name_the_valid_choices(cluttered_env) -> None:
    with pytest.raises(UnknownNameError, match="reset option 'targte'.*target"):
        cluttered_env.reset(seed=0, options={"targte": "obj1"})
    with pytest.raises(UnknownNameError, match=r"options\['target'\].*Valid choices: .*obj"):
        cluttered_env.reset(seed=0, options={"target": "no_such_object"})


def test_bad_verdict_is_an_argument_error() -> None:
    with pytest.raises(EnvArgumentError, match="verdict must be one of standard, shake"):
        gym.make(CLUTTERED, verdict="wobble")


def _shake_episode(seed: int) -> tuple[dict, list[float]]:
    """One oracle episode under the shake verdict; the TCP's distance from the hold pose at
    every control step of the shake."""
    env = gym.make(CLUTTERED, verdict="shake")
    base = env.unwrapped
    distances: list[float] = []
    original = sv.shake_and_judge

    def recording(executor, *args):
        hold = executor.commanded_tcp_pose()
        executor.on_control_step = lambda: distances.append(
            float(np.linalg.norm(base.data.site_xpos[executor.site_id] - hold[:3, 3]))
        )
        return original(executor, *args)

    import lgrasp_env.envs.lang_grasp_env as env_module

    env_module.shake_and_judge = recording
    try:
        obs, _ = env.reset(seed=seed)
        policy = OraclePolicy()
        policy.reset(env)
        _, _, _, _, info = env.step(policy.act(obs))
    finally:
        env_module.shake_and_judge = original
        env.close()
    return info, distances


@functools.cache
def _shake_episode_cached(seed: int) -> tuple[dict, list[float]]:
    return _shake_episode(seed)


def _first_shake_episode(wanted, seeds: range = range(12)) -> tuple[dict, list[float]]:
    """The first oracle shake episode of ``seeds`` whose info ``wanted`` accepts. Which seed
    that is can differ between CPUs (a borderline grasp flips), so none is pinned."""
    for seed in seeds:
        info, distances = _shake_episode_cached(seed)
        if wanted(info):
            return info, distances
    raise AssertionError(f"no oracle shake episode among seeds {seeds} is one of those wanted")


def test_shake_moves_the_gripper_by_its_amplitude_and_a_firm_grasp_survives() -> None:
    info, distances = _first_shake_episode(lambda i: i["success"])
    assert info["verdict_mode"] == "shake"
    assert info["success"] and info["slipped_in_shake"] is False
    duration = (
        sv.SHAKE_LATERAL_CYCLES / sv.SHAKE_LATERAL_HZ
        + sv.SHAKE_TWIST_CYCLES / sv.SHAKE_TWIST_HZ
        + sv.SHAKE_SETTLE_S
    )
    assert info["phase_times"]["shake"] == pytest.approx(duration, abs=0.03)
    # The physical TCP follows the documented lateral amplitude (servo lag aside) and ends
    # back at the hold pose.
    assert 0.8 * sv.SHAKE_LATERAL_M < max(distances) < 1.3 * sv.SHAKE_LATERAL_M
    assert distances[-1] < 0.003


def test_shake_drops_a_weak_grasp_as_slipped() -> None:
    # An oracle grasp that holds through the standard verdict's hold and is lost in the shake.
    info, _ = _first_shake_episode(lambda i: i.get("slipped_in_shake") is True)
    assert not info["success"]
    assert info["failure_reason"] == "slipped"
    assert "held through the hold, lost in the shake" in info["failure_detail"]


def test_prompt_swap_records_oracle_follows_the_words_random_does_not() -> None:
    runner = EpisodeRunner()
    try:
        records = [
            runner.run(EpisodeTask(CLUTTERED, "primitives", "all", policy, seed, variant))
            for policy in ("oracle", "random")
            for seed in (0, 1)
            for variant in ("nominal", "prompt_swap")
        ]
    finally:
        runner.close()
    nominal = {(r["policy"], r["seed"]): r for r in records if r["variant"] == "nominal"}
    swaps = [r for r in records if r["variant"] == "prompt_swap"]
    for r in records:
        assert r["error"] is None and r["verdict_mode"] == "standard"
        assert "attempts" not in r and "max_attempts" not in r
    for r in swaps:
        paired = nominal[r["policy"], r["seed"]]
        assert r["swap_of"] == r["seed"] and r["swap_target"]
        assert r["target"] != paired["target"] == r["nominal_target"]
        assert r["objects"] == paired["objects"]
        assert r["follows_words"] == (r["lifted_object"] == r["target"])
        if r["policy"] == "random":  # its action comes from the seed: the same grasp twice
            assert r["action"] == paired["action"] and not r["follows_words"]
        else:
            assert r["follows_words"] and r["success"]
    (section,) = variant_sections(records)
    grounding = {row[0]: row for row in section.rows}
    assert grounding["oracle"][6].startswith("1.00")  # oracle grounding score
    assert grounding["random"][8].startswith("0.00")  # random: of all pairs


def test_attempts_and_randomized_records() -> None:
    runner = EpisodeRunner()
    try:
        retried = runner.run(EpisodeTask(CLUTTERED, "primitives", "all", "random", 0,
                                         "randomized", 2))  # fmt: skip
        first = runner.run(EpisodeTask(CLUTTERED, "primitives", "all", "oracle", 0, "nominal", 2))
    finally:
        runner.close()
    assert retried["variant"] == "randomized" and retried["max_attempts"] == 2
    assert retried["randomization"]["table_material"]  # the appearance was drawn
    # Random misses: both attempts used, the second on a new observation.
    assert retried["attempts"] == 2 and retried["success_first_attempt"] is False
    assert first["attempts"] == 1 and first["success_first_attempt"] is True and first["success"]
    sections = {s.title.split(":")[0] for s in variant_sections([retried, first])}
    assert sections == {"Attempts"}  # the randomised record has no nominal twin here


def _record(policy, seed, variant="nominal", **fields) -> dict:
    base = {"env_id": CLUTTERED, "object_set": "primitives", "object_split": "all",
            "policy": policy, "seed": seed, "variant": variant, "success": False,
            "failure_reason": "missed", "target": "a", "lifted_object": None}  # fmt: skip
    return {**base, **fields}


def test_grounding_score_counts_pairs_by_what_was_lifted() -> None:
    records = []
    for seed in range(4):
        # "reader" lifts what the words name; "blind" lifts object a in both episodes.
        records.append(_record("reader", seed, target="a", lifted_object="a", success=True))
        records.append(_record("reader", seed, "prompt_swap", target="b", lifted_object="b",
                               success=True, swap_target="b"))  # fmt: skip
        records.append(_record("blind", seed, target="a", lifted_object="a", success=True))
        records.append(_record("blind", seed, "prompt_swap", target="b", lifted_object="a",
                               failure_reason="wrong_object", swap_target="b"))  # fmt: skip
    records.append(_record("blind", 9))  # nothing lifted in either: left out of the score
    records.append(_record("blind", 9, "prompt_swap", target="b", swap_target="b"))
    (section,) = variant_sections(records)
    rows = {row[0]: row for row in section.rows}
    assert rows["reader"][6] == "1.00 [0.51, 1.00]"
    assert rows["blind"][6] == "0.00 [0.00, 0.49]" and rows["blind"][7] == "4 / 1"
    assert rows["blind"][3].startswith("0.80")  # nominal success over its 5 pairs


def test_shake_and_robustness_tables_from_records() -> None:
    records = [
        _record("p", 0, verdict_mode="shake", success=True),
        _record("p", 1, verdict_mode="shake", failure_reason="slipped", slipped_in_shake=True),
        _record("p", 2, verdict_mode="shake", failure_reason="slipped", slipped_in_shake=False),
    ]
    (shake,) = variant_sections(records)
    row = shake.rows[0]
    assert row[3].startswith("0.67") and row[4].startswith("0.33")  # success std / shake
    assert row[5].startswith("0.33") and row[6].startswith("0.67")  # slipped std / shake
    twins = [_record("p", s, success=True) for s in range(4)]
    twins += [_record("p", s, "randomized", success=s < 1) for s in range(4)]
    (robust,) = variant_sections(twins)
    assert robust.rows[0][5] == "+75 pp" and robust.rows[0][6] == "3 / 0"


def test_bad_variant_flags_name_the_flag_and_range() -> None:
    with pytest.raises(ConfigError, match=r"--attempts must be in \[1, 10\] \(got 0\)"):
        prepare(RunConfig(policies=("random",), attempts=0))
    with pytest.raises(ConfigError, match="--verdict must be one of standard, shake"):
        prepare(RunConfig(policies=("random",), verdict="wobble"))  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="--prompt-swap needs a Cluttered env"):
        prepare(RunConfig(policies=("random",), envs=("LangGrasp-Single-v0",), prompt_swap=True))


def _outcomes(out: Path) -> list[dict]:
    records = list(read_records(out / "episodes.jsonl"))
    for r in records:
        r.pop("timings")
    return records


def test_prompt_swap_serial_equals_two_workers_and_old_records_resume(tmp_path: Path) -> None:
    def config(out: Path, workers: int) -> RunConfig:
        return RunConfig(policies=("random",), envs=(CLUTTERED,), episodes=1, seed=4, out=out,
                         workers=workers, quiet=True, verify=0, prompt_swap=True)  # fmt: skip

    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    run(config(serial, 1))
    run(config(parallel, 2))
    assert _outcomes(serial) == _outcomes(parallel)
    assert len(_outcomes(serial)) == 2
    summary = (serial / "summary.md").read_text()
    assert "## Grounding: prompt swap" in summary
    assert "variant" in (serial / "episodes.csv").read_text().splitlines()[0]

    # A folder written before variants existed: its nominal records count as done.
    lines = (serial / "episodes.jsonl").read_text().splitlines()
    old = [json.loads(x) for x in lines]
    old = [{k: v for k, v in r.items() if k not in ("variant", "verdict_mode")} for r in old
           if r["variant"] == "nominal"]  # fmt: skip
    (serial / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in old))
    run(config(serial, 1))
    header = json.loads((serial / "run.json").read_text())
    assert header["episodes_done_at_start"] == 1 and header["episodes_run"] == 1
