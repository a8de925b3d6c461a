"""Pose goal: a bone's tip at a point and its world rotation equal to a given one, at once.

Six rows: the position rows of `position` and the orientation rows of `orientation`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ikviewer.ik.goals.base import (
    GoalKind,
    check_bone,
    check_point,
    check_rotation,
    check_weight,
)


@dataclass(frozen=True, eq=False)
class PoseGoal:
    """`bone`'s tip at `target_world` (3,) and its rotation G at `rotation_world` (3, 3)."""

    bone: str
    target_world: np.ndarray
    rotation_world: np.ndarray
    weight: float = 1.0

    kind = GoalKind.POSE
    has_position = True
    has_orientation = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "bone", check_bone(self.bone, "goal"))
        where = f"goal on {self.bone}"
        object.__setattr__(self, "target_world", check_point(self.target_world,
                                                             f"{where}: position"))
        object.__setattr__(self, "rotation_world", check_rotation(self.rotation_world,
                                                                  f"{where}: orientation"))
        object.__setattr__(self, "weight", check_weight(self.weight, where))
