"""Position goal: the tip of a bone at a world point; and the batched position kernels.

Residual (as the solver uses it): ``e = target - tip`` (file units). Jacobian of the tip,
``d tip / d q_j``: ``w_j x (tip - pivot_j)`` for a rotation DOF turning about world axis w_j
through its bone's start, ``w_j`` for a translation DOF, and 0 for a DOF that is not on the
bone's path to the root. Solving ``J dq = e`` moves the tip towards the target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ikviewer.ik.goals.base import GoalKind, check_bone, check_point, check_weight
from ikviewer.kinematics.rotations import stack_last


@dataclass(frozen=True, eq=False)
class PositionGoal:
    """The tip of `bone` at `target_world` (3,) file units, with a weight > 0."""

    bone: str
    target_world: np.ndarray
    weight: float = 1.0

    kind = GoalKind.POSITION
    has_position = True
    has_orientation = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "bone", check_bone(self.bone, "goal"))
        object.__setattr__(self, "target_world",
                           check_point(self.target_world, f"goal on {self.bone}: position"))
        object.__setattr__(self, "weight", check_weight(self.weight, f"goal on {self.bone}"))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products over the last axis, broadcasting (cheaper than np.cross when small)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return stack_last(a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


def position_jacobian(axes: np.ndarray, pivots: np.ndarray, tips: np.ndarray,
                      depends: np.ndarray, is_rotation: np.ndarray,
                      all_rotations: bool = False, depends_all: bool = False) -> np.ndarray:
    """d tip / d q for several tips at once.

    Args:
        axes: (F, n, 3) world axes of the moving DOFs.
        pivots: (F, n, 3) pivot (bone start) of each DOF.
        tips: (F, m, 3) the goals' tips.
        depends: (m, n) 1 where DOF j lies on goal i's path to the root, else 0 (-1: it
            moves the rest of the body about the goal; see `ikviewer.ik.driver`).
        is_rotation: (n,) bool.
        all_rotations: every DOF is a rotation (a shortcut the caller knows).
        depends_all: every DOF moves every goal (a shortcut the caller knows).

    Returns:
        (F, m, 3, n) Jacobian blocks.
    """
    lever = tips[:, :, None, :] - pivots[:, None, :, :]  # (F, m, n, 3)
    moment = cross(axes[:, None], lever)
    if not all_rotations:
        moment = np.where(is_rotation[:, None], moment, axes[:, None])
    if not depends_all:
        moment = moment * depends[None, :, :, None]
    return moment.swapaxes(-1, -2)


def point_motion(axes: np.ndarray, pivots: np.ndarray, point: np.ndarray, mask: np.ndarray,
                 is_rotation: np.ndarray) -> np.ndarray:
    """(L, 3, n) d point / d q for one (L, 3) point that the variables move as (n,) `mask`
    says (1 on its path, 0 off it, -1 turning the rest of the body about it): the
    position goal's Jacobian of a single point."""
    lever = point[:, None, :] - pivots  # (L, n, 3)
    moment = np.where(is_rotation[:, None], cross(axes, lever), axes)
    return (moment * mask[None, :, None]).swapaxes(-1, -2)


def direction_motion(axes: np.ndarray, direction: np.ndarray, mask: np.ndarray,
                     is_rotation: np.ndarray) -> np.ndarray:
    """(L, 3, n) d direction / d q for an (L, 3) direction fixed in a bone whose frame the
    variables move as (n,) `mask` says: ``w_j x d`` for rotations, 0 for translations."""
    moment = cross(axes, direction[:, None, :]) * (mask * is_rotation)[None, :, None]
    return moment.swapaxes(-1, -2)
