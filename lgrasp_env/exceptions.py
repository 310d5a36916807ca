"""Exception hierarchy: every error the suite raises on purpose derives from LGraspError."""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class LGraspError(Exception):
    """Root of the suite's own errors."""


class InvalidActionError(LGraspError, ValueError):
    """An action (grasp) is malformed: NaN, out of range, wrong shape. Names the field."""


class EnvArgumentError(LGraspError, ValueError):
    """An env constructor argument is out of range or of the wrong type. Names it and the
    valid range."""


class UnknownNameError(LGraspError, KeyError):
    """A name (object, object set, policy, env option) is not one of the valid choices."""

    def __init__(self, kind: str, name: str, choices: Iterable[str]):
        self.kind, self.name, self.choices = kind, name, sorted(choices)
        hint = difflib.get_close_matches(name, self.choices, n=1)
        did_you_mean = f" Did you mean {hint[0]!r}?" if hint else ""
        super().__init__(
            f"unknown {kind} {name!r}.{did_you_mean} Valid choices: {', '.join(self.choices)}"
        )

    def __str__(self) -> str:  # KeyError would otherwise repr() the message
        return str(self.args[0])


class AssetError(LGraspError):
    """A required asset (menagerie model, object mesh, texture) is missing or unreadable."""


class SceneError(LGraspError):
    """A scene could not be built (e.g. objects could not be placed without interpenetration)."""
