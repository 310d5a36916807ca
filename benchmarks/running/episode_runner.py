"""One benchmark episode: reset with its seed, ask the policy, step once, build the record.

An ``EpisodeRunner`` lives in one process (the main one, a pool worker or a Ray actor) and
keeps one env per (env id, object set, split) and one instance per policy spec, so each is
built once per worker. Every episode is a pure function of its ``EpisodeTask``: the env is
reset with the episode seed, and a policy that wants randomness gets the same seed through
its optional ``seed_episode(seed)`` hook, so where an episode runs does not change it.
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmarks.running.episode_variants import (
    NO_SWAP_TARGET,
    NOMINAL,
    PROMPT_SWAP,
    RANDOMIZED,
    swap_target,
    variant_env_kwargs,
)
from lgrasp_env.exceptions import InvalidActionError

POLICY_ERROR = "policy_error"
# The policy ended its process or tried to (SystemExit, os._exit, a segfault): contained by
# the runner or its supervisor, it costs that one episode.
POLICY_CRASH = "policy_crash"
POLICY_TIMEOUT = "policy_timeout"  # the policy did not answer within --policy-timeout
INVALID_GRASP = "invalid_grasp"
ENV_ERROR = "env_error"  # the env itself raised: a bug to report, recorded instead of a crash
# The policy said it found no grasp it trusts (``last_decision["confident"]`` False) and its
# best guess failed; the env's own verdict is kept in ``env_failure_reason``.
LOW_CONFIDENCE = "low_confidence"
# The policy server did not answer in time: an outage, not the policy's result.
POLICY_UNAVAILABLE = "policy_unavailable"
# Outcomes that say nothing about the policy: a resumed run runs these episodes again.
RETRIED_ON_RESUME = (ENV_ERROR, POLICY_UNAVAILABLE)
# Phases an episode reports to a supervisor: the policy's turn (timed) and the env's.
PolicyPhaseHook = Callable[[str, dict[str, Any]], None]


@dataclass(frozen=True, order=True)
class EpisodeTask:
    """Everything that determines an episode."""

    env_id: str
    object_set: str
    object_split: str
    policy: str
    seed: int
    variant: str = NOMINAL  # nominal | prompt_swap | randomized (see ``VARIANTS``)
    max_attempts: int = 1  # grasps the policy may try (--attempts)
    verdict: str = "standard"  # standard | shake (--verdict)

    @property
    def key(self) -> tuple[str, str, str, str, int, str, int, str]:
        return (
            self.env_id, self.object_set, self.object_split, self.policy, self.seed,
            self.variant, self.max_attempts, self.verdict,
        )  # fmt: skip

    def record_fields(self) -> dict[str, Any]:
        """The fields that open every record of this episode, a crashed worker's included
        (what resume and the reports match records by)."""
        return {
            "env_id": self.env_id,
            "object_set": self.object_set,
            "object_split": self.object_split,
            "policy": self.policy,
            "seed": self.seed,
            "variant": self.variant,
            "verdict_mode": self.verdict,
            **({"max_attempts": self.max_attempts} if self.max_attempts > 1 else {}),
        }


def to_jsonable(value: Any) -> Any:
    """Numpy arrays/scalars, tuples and dataclass-free containers → plain JSON values."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating | float):
        f = float(value)
        return f if math.isfinite(f) else repr(f)  # JSON has no NaN/inf; keep them readable
    if value is None or isinstance(value, bool | int | str):
        return value
    return repr(value)


def _env_key(task: EpisodeTask) -> tuple[str, str, str, bool, int, str]:
    """Tasks that share an env: the same id, objects, appearance, attempts and verdict."""
    randomized = task.variant == RANDOMIZED
    return (task.env_id, task.object_set, task.object_split, randomized, task.max_attempts,
            task.verdict)  # fmt: skip


class EpisodeRunner:
    """Runs ``EpisodeTask``s in this process, caching envs and policies."""

    def __init__(
        self,
        env_kwargs: dict[str, Any] | None = None,
        policy_specs: dict[str, str] | None = None,
        phase_hook: PolicyPhaseHook | None = None,
    ):
        """``phase_hook(phase, record)`` is called with ``"policy"`` (and the record so far)
        right before the policy's code runs and with ``"env"`` right after, so a supervisor in
        another process can time the policy and say whose fault a dead worker was."""
        # Timings are wall-clock and thus off by default in the env; the records keep them.
        self.env_kwargs = {"report_timings": True, **(env_kwargs or {})}
        self.phase_hook = phase_hook
        # label → spec to load (e.g. a file path made absolute, for workers in another cwd)
        self.policy_specs = dict(policy_specs or {})
        self._envs: dict[tuple[str, str, str, bool, int, str], Any] = {}
        self._policies: dict[str, Any] = {}

    def env(self, task: EpisodeTask) -> Any:
        key = _env_key(task)
        if key not in self._envs:
            import gymnasium as gym

            import lgrasp_env  # noqa: F401  (registers the env ids)

            self._envs[key] = gym.make(
                task.env_id,
                object_set=task.object_set,
                object_split=task.object_split,
                **{**self.env_kwargs, **variant_env_kwargs(task)},
            )
        return self._envs[key]

    def policy(self, spec: str) -> Any:
        if spec not in self._policies:
            from benchmarks.running.policy_loading import load_policy

            self._policies[spec] = load_policy(self.policy_specs.get(spec, spec))
        return self._policies[spec]

    def run(self, task: EpisodeTask) -> dict[str, Any]:
        """Run one episode and return its record; failures become records, never raises."""
        record: dict[str, Any] = {
            **task.record_fields(),
            "success": False,
            "failure_reason": None,
            "error": None,
        }
        timings: dict[str, float] = {}
        start = time.perf_counter()
        try:
            env = self.env(task)
            obs, info = env.reset(seed=task.seed)
            if task.variant == PROMPT_SWAP:
                target = swap_target(env, task.seed)
                record.update(swap_of=task.seed, swap_target=None, nominal_target=info["target"])
                if target is None:
                    timings["episode_s"] = time.perf_counter() - start
                    record.update(failure_reason=NO_SWAP_TARGET, timings=timings)
                    return record
                obs, info = env.reset(seed=task.seed, options={"target": target})
                record["swap_target"] = info["target_name"]
        except Exception:  # noqa: BLE001  (an env bug must not end a 400-episode run)
            self._drop_env(task)
            return self._failed(record, ENV_ERROR, traceback.format_exc(), timings, start)
        timings["reset_s"] = time.perf_counter() - start
        record.update(
            objects=to_jsonable(info.get("objects")),
            target=to_jsonable(info.get("target")),
            instruction=str(obs.get("instruction", info.get("instruction", ""))),
            instruction_meta=to_jsonable(info.get("instruction_meta")),
        )
        if task.variant == RANDOMIZED:
            record["randomization"] = to_jsonable(info.get("randomization"))

        policy_s, first_reason = 0.0, None
        for attempt in range(1, task.max_attempts + 1):
            try:
                action, act_s = self._policy_turn(task, env, obs, record, first=attempt == 1)
                policy_s += act_s
            except Exception as error:  # noqa: BLE001  (a policy bug is that policy's result)
                from benchmarks.policy_server import PolicyUnavailableError

                reason = POLICY_UNAVAILABLE if isinstance(error, PolicyUnavailableError) else None
                return self._failed(
                    record, reason or POLICY_ERROR, traceback.format_exc(), timings, start
                )
            except (SystemExit, GeneratorExit):  # the policy tried to end the run: contain it
                self._policies.pop(task.policy, None)
                return self._failed(record, POLICY_CRASH, traceback.format_exc(), timings, start)
            try:
                obs, _, terminated, _, step_info = env.step(action)
            except InvalidActionError as error:
                return self._failed(
                    record, INVALID_GRASP, f"{type(error).__name__}: {error}", timings, start
                )
            except Exception:  # noqa: BLE001
                self._drop_env(task)
                return self._failed(record, ENV_ERROR, traceback.format_exc(), timings, start)
            if attempt == 1:
                first_reason = step_info.get("failure_reason")
                record["success_first_attempt"] = bool(step_info.get("success", False))
            if terminated:
                break
        timings["policy_s"] = policy_s / attempt  # per act call, comparable across --attempts

        record.update(
            success=bool(step_info.get("success", False)),
            failure_reason=step_info.get("failure_reason"),
            failure_detail=step_info.get("failure_detail", ""),
            target=to_jsonable(step_info.get("target", record["target"])),
            lifted_object=to_jsonable(step_info.get("lifted_object")),
            executed_pose=to_jsonable(step_info.get("executed_pose")),
            warnings=to_jsonable(step_info.get("warnings", [])),
        )
        if "aimed_object" in step_info:  # the object the (last) grasp went for
            record["aimed_object"] = to_jsonable(step_info["aimed_object"])
        if task.max_attempts > 1:
            record.update(attempts=attempt, first_attempt_failure_reason=first_reason)
        else:
            del record["success_first_attempt"]
        if "slipped_in_shake" in step_info:
            record["slipped_in_shake"] = bool(step_info["slipped_in_shake"])
        if task.variant == PROMPT_SWAP:
            record["follows_words"] = record["lifted_object"] == record["target"]
        if not record["success"] and record.get("policy_info", {}).get("confident") is False:
            record["env_failure_reason"] = record["failure_reason"]
            record["failure_reason"] = LOW_CONFIDENCE
        env_timings = step_info.get("timings") or {}
        # The env's own keys (seconds, plus any counters it adds), prefixed to keep them apart.
        timings.update({f"env_{k}": float(v) for k, v in env_timings.items()})
        timings["episode_s"] = time.perf_counter() - start
        record["timings"] = timings
        return record

    def _policy_turn(
        self, task: EpisodeTask, env: Any, obs: dict[str, Any], record: dict[str, Any], first: bool
    ) -> tuple[Any, float]:
        """The policy's turn (timed by a supervisor through the phase hook): loading it and
        ``reset`` on the first attempt, then ``act`` on the current observation. Returns the
        action and the seconds ``act`` took."""
        try:
            # The policy's turn includes loading it: its constructor is the policy's code too.
            if self.phase_hook is not None:
                self.phase_hook("policy", record)
            policy = self.policy(task.policy)
            if first:
                seed_hook = getattr(policy, "seed_episode", None)
                if callable(seed_hook):
                    seed_hook(task.seed)
                policy.reset(env)
            t0 = time.perf_counter()
            action = policy.act(obs)
            act_s = time.perf_counter() - t0
            # Inside the try: an action that is not numeric at all is the policy's bug too.
            record["action"] = to_jsonable(np.asarray(action, dtype=np.float64).reshape(-1))
            decision = getattr(policy, "last_decision", None)
            if isinstance(decision, dict) and decision:
                record["policy_info"] = to_jsonable(decision)
            return action, act_s
        finally:
            if self.phase_hook is not None:
                self.phase_hook("env", record)

    @staticmethod
    def _failed(
        record: dict[str, Any], reason: str, error: str, timings: dict[str, float], start: float
    ) -> dict[str, Any]:
        timings["episode_s"] = time.perf_counter() - start
        record.update(success=False, failure_reason=reason, error=error, timings=timings)
        return record

    def _drop_env(self, task: EpisodeTask) -> None:
        """Forget an env that raised, closing it first: a renderer left to the garbage
        collector frees its GL objects in whichever context is current, another env's."""
        env = self._envs.pop(_env_key(task), None)
        if env is not None:
            try:
                env.close()
            except Exception:  # noqa: BLE001  (a broken env may fail to close; it is dropped)
                pass

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()
        for policy in self._policies.values():
            closer = getattr(policy, "close", None)
            if callable(closer):
                closer()
        self._policies.clear()
