"""The top level of ``benchmarks/`` holds only commands, and its docstring lists every one."""

from __future__ import annotations

import ast
from pathlib import Path

import benchmarks

ROOT = Path(benchmarks.__file__).parent


def _is_command(path: Path) -> bool:
    """Whether the module has an ``if __name__ == "__main__":`` block."""
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.If) and "__main__" in ast.unparse(node.test):
            return True
    return False


def test_every_top_level_module_is_a_command_named_in_the_index():
    modules = sorted(p for p in ROOT.glob("*.py") if p.name != "__init__.py")
    assert modules
    not_commands = [p.name for p in modules if not _is_command(p)]
    assert not not_commands, f"move shared code into a package: {not_commands}"
    index = benchmarks.__doc__ or ""
    unlisted = [p.stem for p in modules if f"``{p.stem}``" not in index]
    assert not unlisted, f"benchmarks/__init__.py does not list {unlisted}"


def test_the_index_names_no_missing_command():
    index = benchmarks.__doc__ or ""
    listing = index.split("Only commands live")[0]
    named = {part.split("``")[0] for part in listing.split("``")[1::2] if part}
    named = {name for name in named if name.replace(".", "").replace("_", "").isalnum()}
    missing = [n for n in named if not (ROOT / (n.replace(".", "/") + ".py")).is_file()]
    assert not missing, missing
