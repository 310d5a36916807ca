"""Resolve a policy spec from the command line into a ``Policy`` instance.

A spec is one of: a registered name (``oracle``, ``graspmamba``; see ``policies.load``), a
name that an installed package registers in the entry-point group ``lgrasp_env.policies``,
a checkpoint file (``runs/train-x/best.pt``: ``policies.load_checkpoint``), a file and class
(``path/to/file.py:MyPolicy``), a module and class (``pkg.module:MyPolicy``),
or the address of a policy server (``tcp://127.0.0.1:5555``, see ``policy_server``).
A registered learned name or a checkpoint may end in ``@peak`` or ``@region``: where its
grasps are read (``LearnedGraspPolicy``'s ``centre``; ``graspmamba@peak`` is the reading of the
runs before 2026-12-22). The spec string itself is the policy's label in every result file,
so the two readings never share one.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import sys
from pathlib import Path
from typing import Any

from lgrasp_env.exceptions import UnknownNameError

ENTRY_POINT_GROUP = "lgrasp_env.policies"
SPEC_FORMS = "path/to/checkpoint.pt, path/to/file.py:Class, package.module:Class, tcp://HOST:PORT"
DECODE_SEPARATOR = "@"  # graspmamba@peak, runs/x/best.pt@region


def split_decode(spec: str) -> tuple[str, str | None]:
    """(spec without its ``@centre`` suffix, the centre or None). Only a registered name or a
    ``.pt`` path carries one; anything else comes back whole."""
    import policies

    base, sep, centre = spec.rpartition(DECODE_SEPARATOR)
    if not sep or spec.startswith("tcp://"):
        return spec, None
    if base in policies.available_policies() or (base.endswith(".pt") and "://" not in base):
        return base, centre
    return spec, None


def entry_point_names() -> tuple[str, ...]:
    """Policy names that installed packages add through the ``lgrasp_env.policies`` group."""
    return tuple(sorted(ep.name for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)))


def valid_policy_names() -> tuple[str, ...]:
    """Every bare name ``load_policy`` accepts: the registry, then the entry points."""
    import policies

    registered = policies.available_policies()
    return registered + tuple(n for n in entry_point_names() if n not in registered)


def load_policy(spec: str, **kwargs: Any) -> Any:
    """Build the policy ``spec`` names; ``kwargs`` go to its constructor or factory."""
    import policies

    spec, centre = split_decode(spec)
    if centre is not None:
        from policies.models.grasp_decoding import CENTRES

        if centre not in CENTRES:
            raise UnknownNameError("decode centre (the part after '@')", centre, CENTRES)
        kwargs = {**kwargs, "centre": centre}
    if spec.startswith("tcp://"):
        from benchmarks.policy_server import RemotePolicy

        return RemotePolicy(spec, **kwargs)
    if spec in policies.available_policies():
        return policies.load(spec, **kwargs)
    if spec.endswith(".pt") and "://" not in spec:
        return policies.load_checkpoint(spec, **kwargs)
    entry_points = {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}
    if spec in entry_points:
        return _instantiate(entry_points[spec].load(), spec, kwargs)
    if ":" in spec:
        location, _, attr = spec.rpartition(":")
        if location.endswith(".py"):
            return _instantiate(_attr_from_file(Path(location), attr, spec), spec, kwargs)
        return _instantiate(_attr_from_module(location, attr, spec), spec, kwargs)
    raise UnknownNameError(
        f"policy (or use one of the forms {SPEC_FORMS})", spec, valid_policy_names()
    )


def spec_file(spec: str) -> Path | None:
    """The one file ``spec`` loads its weights or code from (a registered name's checkpoint, a
    ``.pt`` path, a ``file.py:Class`` source), or None (servers, modules, entry points, and
    registered policies without a checkpoint such as ``oracle``)."""
    import policies

    spec, _ = split_decode(spec)
    if spec.startswith("tcp://"):
        return None
    if spec in policies.available_policies():
        return policies.checkpoint_path(spec)
    if spec.endswith(".pt"):
        return Path(spec)
    location, sep, _ = spec.rpartition(":")
    return Path(location) if sep and location.endswith(".py") else None


def _attr_from_file(path: Path, attr: str, spec: str) -> Any:
    if not path.is_file():
        raise FileNotFoundError(f"policy spec {spec!r}: no such file {path.resolve()}")
    # A stable, path-derived module name lets pickling (spawned workers) find the class again.
    digest = hashlib.sha1(str(path.resolve()).encode()).hexdigest()[:10]
    module_name = f"lgrasp_user_policy_{path.stem}_{digest}"
    module = sys.modules.get(module_name)
    if module is None:
        module_spec = importlib.util.spec_from_file_location(module_name, path)
        if module_spec is None or module_spec.loader is None:
            raise ImportError(f"policy spec {spec!r}: cannot import {path}")
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[module_name] = module
        module_spec.loader.exec_module(module)
    return _get_attr(module, attr, spec)


def _attr_from_module(module_name: str, attr: str, spec: str) -> Any:
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as error:
        raise UnknownNameError(
            f"policy module (from spec {spec!r}; or use one of the forms {SPEC_FORMS})",
            module_name,
            valid_policy_names(),
        ) from error
    return _get_attr(module, attr, spec)


def _get_attr(module: Any, attr: str, spec: str) -> Any:
    if not hasattr(module, attr):
        public = [n for n in vars(module) if not n.startswith("_") and callable(vars(module)[n])]
        raise UnknownNameError(f"class in policy spec {spec!r}", attr, public)
    return getattr(module, attr)


def _instantiate(factory: Any, spec: str, kwargs: dict[str, Any]) -> Any:
    policy = factory(**kwargs)
    for method in ("reset", "act"):
        if not callable(getattr(policy, method, None)):
            raise TypeError(
                f"policy spec {spec!r} built a {type(policy).__name__} without a {method}() "
                "method; a policy implements reset(env) and act(obs) (see policies/policy.py)"
            )
    return policy
