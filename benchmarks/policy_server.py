"""Serve a policy from its own process (or virtual environment) over ZeroMQ.

Models with dependencies that clash with the benchmark's (another torch, another numpy)
run behind a ``PolicyServer`` in their own interpreter; the runner talks to them through
``RemotePolicy``, which implements the policy protocol. Start a server with::

    python -m benchmarks.policy_server --policy graspmamba --address tcp://127.0.0.1:5555

and benchmark it with ``python -m benchmarks.run --policies tcp://127.0.0.1:5555``.

Wire format (pyzmq, REQ client → ROUTER server): a JSON header frame, then one raw frame
per numpy array; arrays appear in the header as ``{"__ndarray__": i, "dtype", "shape"}``.
Requests are ``hello``, ``reset {seed}``, ``act {obs}`` and ``close``. Each connected client
gets its own policy instance, so parallel workers sharing a server do not mix episodes; a
client silent for ``session_ttl_s`` (one that died without ``close``) loses its instance.

A server that does not answer within the client's timeout (``tcp://HOST:PORT?timeout=S``,
default 30 s) raises ``PolicyUnavailableError``: the runner records ``policy_unavailable``,
kept apart from the policy's own ``policy_error`` and run again on resume.

``reset`` sends only what a learned policy may see: the episode seed (handed to the policy's
``seed_episode`` hook, so ``random`` draws the same actions as in-process), never the env.
Privileged policies (the oracle) read the env in ``reset`` and therefore are not supported
remotely; their ``reset(None)`` fails and is reported as the episode's ``policy_error``.
"""

from __future__ import annotations

import json
import time
import traceback
from dataclasses import dataclass
from typing import Any
from urllib.parse import parse_qs, urlsplit

import numpy as np

from lgrasp_env.exceptions import LGraspError

DEFAULT_TIMEOUT_S = 30.0
DEFAULT_SESSION_TTL_S = 600.0


class RemotePolicyError(LGraspError):
    """The served policy raised; the message carries the server-side traceback."""


class PolicyUnavailableError(LGraspError, TimeoutError):
    """The policy server did not answer in time: an outage, not the policy's result."""


def split_address(spec: str) -> tuple[str, float]:
    """``tcp://HOST:PORT?timeout=S`` -> (``tcp://HOST:PORT``, S seconds; default 30)."""
    parts = urlsplit(spec)
    options = parse_qs(parts.query)
    unknown = sorted(set(options) - {"timeout"})
    if unknown:
        raise ValueError(
            f"policy server spec {spec!r}: unknown option(s) {unknown}; valid: timeout"
        )
    timeout = DEFAULT_TIMEOUT_S
    if "timeout" in options:
        try:
            timeout = float(options["timeout"][-1])
        except ValueError:
            timeout = float("nan")
        if not timeout > 0:
            raise ValueError(
                f"policy server spec {spec!r}: timeout must be a number of seconds > 0, "
                f"got {options['timeout'][-1]!r}"
            )
    return f"{parts.scheme}://{parts.netloc}", timeout


def encode(payload: dict[str, Any]) -> list[bytes]:
    """A message as frames: JSON header with array placeholders, then the array buffers."""
    buffers: list[bytes] = []

    def pack(value: Any) -> Any:
        if isinstance(value, np.ndarray):
            array = np.ascontiguousarray(value)
            buffers.append(array.tobytes())
            return {"__ndarray__": len(buffers) - 1, "dtype": array.dtype.str, "shape": array.shape}
        if isinstance(value, dict):
            return {str(k): pack(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [pack(v) for v in value]
        if isinstance(value, np.generic):
            return value.item()
        return value

    header = json.dumps(pack(payload)).encode()
    return [header, *buffers]


def decode(frames: list[bytes]) -> dict[str, Any]:
    """Inverse of ``encode``: arrays come back with their dtype and shape, copied."""
    buffers = frames[1:]

    def unpack(value: Any) -> Any:
        if isinstance(value, dict):
            if "__ndarray__" in value:
                raw = buffers[value["__ndarray__"]]
                return (
                    np.frombuffer(raw, dtype=np.dtype(value["dtype"]))
                    .reshape(value["shape"])
                    .copy()
                )
            return {k: unpack(v) for k, v in value.items()}
        if isinstance(value, list):
            return [unpack(v) for v in value]
        return value

    return unpack(json.loads(frames[0]))


class PolicyServer:
    """Answers policy requests on ``address``; one policy instance per connected client."""

    def __init__(
        self,
        policy_spec: str,
        address: str = "tcp://127.0.0.1:0",
        session_ttl_s: float = DEFAULT_SESSION_TTL_S,
    ):
        import zmq

        if not session_ttl_s > 0:
            raise ValueError(f"session_ttl_s must be > 0 seconds, got {session_ttl_s}")
        self.policy_spec = policy_spec
        self.session_ttl_s = session_ttl_s
        self._context = zmq.Context()
        self._socket = self._context.socket(zmq.ROUTER)
        self._socket.setsockopt(zmq.LINGER, 0)
        host, _, port = address.rpartition(":")
        if port in ("0", "*"):
            bound = self._socket.bind_to_random_port(host)
            self.address = f"{host}:{bound}"
        else:
            self._socket.bind(address)
            self.address = address
        self._policies: dict[bytes, Any] = {}
        self._last_seen: dict[bytes, float] = {}

    @property
    def sessions(self) -> int:
        """Clients holding a policy instance now."""
        return len(self._policies)

    def expire_sessions(self, now: float | None = None) -> list[bytes]:
        """Drop the instances of clients silent for longer than ``session_ttl_s``."""
        now = time.monotonic() if now is None else now
        stale = [c for c, t in self._last_seen.items() if now - t > self.session_ttl_s]
        for client in stale:
            self._drop(client)
        return stale

    def _drop(self, client: bytes) -> None:
        self._last_seen.pop(client, None)
        policy = self._policies.pop(client, None)
        closer = getattr(policy, "close", None)
        if callable(closer):
            closer()

    def _policy(self, client: bytes) -> Any:
        if client not in self._policies:
            from benchmarks.running.policy_loading import load_policy

            self._policies[client] = load_policy(self.policy_spec)
        return self._policies[client]

    def handle(self, client: bytes, request: dict[str, Any]) -> dict[str, Any]:
        command = request.get("command")
        if command == "hello":
            policy = self._policy(client)
            return {"ok": True, "name": str(getattr(policy, "name", self.policy_spec))}
        if command == "reset":
            policy = self._policy(client)
            seed_hook = getattr(policy, "seed_episode", None)
            if callable(seed_hook) and request.get("seed") is not None:
                seed_hook(int(request["seed"]))
            policy.reset(None)  # no env crosses the wire: see the module docstring
            return {"ok": True}
        if command == "act":
            action = self._policy(client).act(request["obs"])
            return {"ok": True, "action": np.asarray(action)}
        if command == "close":
            self._drop(client)
            return {"ok": True}
        raise ValueError(f"unknown command {command!r}; valid: act, close, hello, reset")

    def serve_forever(self, max_requests: int | None = None) -> None:
        """Serve until interrupted (or ``max_requests`` requests, for tests)."""
        served = 0
        poll_ms = int(min(self.session_ttl_s, 60.0) * 1000)
        while max_requests is None or served < max_requests:
            self.expire_sessions()
            if not self._socket.poll(poll_ms):
                continue  # idle: expire again, so vanished clients free their instances
            client, _, *frames = self._socket.recv_multipart()
            self._last_seen[client] = time.monotonic()
            try:
                reply = self.handle(client, decode(frames))
            except Exception:  # noqa: BLE001  (the client records it as policy_error)
                reply = {"ok": False, "error": traceback.format_exc()}
            self._socket.send_multipart([client, b"", *encode(reply)])
            served += 1

    def close(self) -> None:
        self._socket.close()
        self._context.term()


class RemotePolicy:
    """The policy protocol, forwarded to a ``PolicyServer`` at ``address``."""

    def __init__(self, address: str, timeout_s: float | None = None):
        """``address``: ``tcp://HOST:PORT``, optionally ``?timeout=S`` (seconds per call,
        default 30); an explicit ``timeout_s`` wins."""
        import zmq

        self.address, spec_timeout = split_address(address)
        self.timeout_ms = int((timeout_s or spec_timeout) * 1000)
        self._context = zmq.Context.instance()
        self._socket: Any = None
        self._connect()
        self.name = str(self._call({"command": "hello"})["name"])
        self._next_seed: int | None = None

    def _connect(self) -> None:
        import zmq

        if self._socket is not None:
            self._socket.close()
        self._socket = self._context.socket(zmq.REQ)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.setsockopt(zmq.RCVTIMEO, self.timeout_ms)
        self._socket.connect(self.address)

    def _call(self, request: dict[str, Any]) -> dict[str, Any]:
        import zmq

        self._socket.send_multipart(encode(request))
        try:
            reply = decode(self._socket.recv_multipart())
        except zmq.Again as error:
            self._connect()  # a REQ socket that missed its reply cannot send again
            raise PolicyUnavailableError(
                f"policy server {self.address} did not answer {request['command']!r} within "
                f"{self.timeout_ms / 1000:g} s (set it with ?timeout=S in the spec)"
            ) from error
        if not reply.get("ok"):
            raise RemotePolicyError(f"policy server {self.address} raised:\n{reply.get('error')}")
        return reply

    def seed_episode(self, seed: int) -> None:
        self._next_seed = seed

    def reset(self, env: Any) -> None:
        del env  # never sent: a remote policy sees only observations
        self._call({"command": "reset", "seed": self._next_seed})

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        return np.asarray(self._call({"command": "act", "obs": dict(obs)})["action"])

    def close(self) -> None:
        if self._socket is not None:
            try:
                self._call({"command": "close"})
            except (TimeoutError, RemotePolicyError):
                pass
            self._socket.close()
            self._socket = None


@dataclass(frozen=True)
class ServeArgs:
    """Serve one policy over ZeroMQ for ``python -m benchmarks.run --policies ADDRESS``."""

    policy: str
    """Policy spec: a registered name, path/to/file.py:Class or package.module:Class."""
    address: str = "tcp://127.0.0.1:5555"
    """Address to bind; port 0 picks a free port (printed on start)."""
    session_ttl: float = DEFAULT_SESSION_TTL_S
    """Seconds after which a silent client's policy instance is dropped (clients that died
    without closing would otherwise hold one each for ever)."""


def main() -> None:
    import tyro

    args = tyro.cli(ServeArgs)
    server = PolicyServer(args.policy, args.address, args.session_ttl)
    print(f"serving {args.policy} on {server.address}", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()


if __name__ == "__main__":
    main()
