"""Pin goal: hold a bone's tip (and, for a pose pin, its rotation) where the start values put
it: a planted foot, or the start bone of a chain through the common ancestor.

The targets are not part of the goal: the driver reads them from the FK of the start values
of each solve (per frame in the batch form), then uses the position and orientation kernels.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from ikviewer.errors import GoalError
from ikviewer.ik.goals.base import GoalKind, check_bone, check_weight


class PinMode(str, Enum):
    """What a pin holds."""

    POSITION = "position"
    POSE = "pose"


@dataclass(frozen=True, eq=False)
class PinGoal:
    """Hold `bone`'s tip (mode position) or tip and rotation (mode pose) where they start."""

    bone: str
    mode: PinMode = PinMode.POSITION
    weight: float = 1.0

    kind = GoalKind.PIN
    has_position = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "bone", check_bone(self.bone, "pin"))
        try:
            object.__setattr__(self, "mode", PinMode(self.mode))
        except ValueError:
            raise GoalError(f"pin on {self.bone}: pin must be 'position' or 'pose', "
                            f"got {self.mode!r}") from None
        object.__setattr__(self, "weight", check_weight(self.weight, f"pin on {self.bone}"))

    @property
    def has_orientation(self) -> bool:  # type: ignore[override]
        """True for a pose pin."""
        return self.mode is PinMode.POSE
