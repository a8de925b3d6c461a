"""Posture: pull the moving DOFs towards a reference pose in the null space of the goals.

Each iteration adds ``N (gain * s * (reference - q))`` to the goals' update, where N projects
onto the motions that leave the goals' rows unchanged to first order (so the posture never
fights the goals), ``gain`` is the posture weight (0.1: a tenth of the way per iteration) and
``s`` the per-DOF stiffness (default 1). Stiffness also weights the goals' own solution: a
stiff DOF (s > 1) takes a smaller share of every update (the least-squares solution is
computed in the coordinates ``q / sqrt(s)``). Only rotation DOFs of bones other than the root
are pulled; the root's position and heading are never pulled towards the rest pose.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from types import MappingProxyType

from ikviewer.errors import GoalError


class PostureReference(str, Enum):
    """Which pose the posture pulls towards."""

    REST = "rest"
    START = "start"


@dataclass(frozen=True)
class Posture:
    """Posture term: weight (gain per iteration, >= 0), reference, per-bone stiffness."""

    weight: float = 0.1
    reference: PostureReference = PostureReference.REST
    stiffness: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if isinstance(self.weight, bool) or not isinstance(self.weight, (int, float)) \
                or not math.isfinite(self.weight) or not 0.0 <= self.weight <= 1.0:
            raise GoalError(f"posture: weight must be a number in [0, 1], got {self.weight!r}")
        try:
            object.__setattr__(self, "reference", PostureReference(self.reference))
        except ValueError:
            raise GoalError(f"posture: reference must be 'rest' or 'start', "
                            f"got {self.reference!r}") from None
        for name, value in dict(self.stiffness).items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0:
                raise GoalError(f"posture: stiffness of {name!r} must be a number > 0, "
                                f"got {value!r}")
        object.__setattr__(self, "stiffness", MappingProxyType(dict(self.stiffness)))
