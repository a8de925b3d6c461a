"""Orientation goal: a bone's world rotation G (as FK defines it) equal to a given rotation.

Residual: ``e = log(R_goal G^T)``, the rotation vector (radians) that would carry the current
rotation onto the goal's, in world coordinates. Turning DOF j by dq about its world axis w_j
changes G to ``exp([w_j] dq) G``, so ``R_goal G'^T = exp([e]) exp(-[w_j] dq)`` and
``d e / d q_j = -J_r^-1(e) w_j`` (J_r: the right Jacobian of SO(3)); the "effector" Jacobian
the solver uses (``J dq = e`` reduces the error) is therefore ``J_r^-1(e) w_j`` for rotation
DOFs on the bone's path, 0 for translations and other DOFs. Exact, not only near e = 0.

In the stacked system orientation rows are multiplied by the problem's ``orientation_scale``
(file units per radian), so that one radian of orientation error weighs like that length of
position error (see `ikviewer.ik.problem`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ikviewer.ik.goals.base import GoalKind, check_bone, check_rotation, check_weight
from ikviewer.kinematics.rotations import right_jacobian_inverse, rotation_log


@dataclass(frozen=True, eq=False)
class OrientationGoal:
    """`bone`'s world rotation G equal to `rotation_world` (3, 3), with a weight > 0."""

    bone: str
    rotation_world: np.ndarray
    weight: float = 1.0

    kind = GoalKind.ORIENTATION
    has_position = False
    has_orientation = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "bone", check_bone(self.bone, "goal"))
        object.__setattr__(self, "rotation_world", check_rotation(
            self.rotation_world, f"goal on {self.bone}: orientation"))
        object.__setattr__(self, "weight", check_weight(self.weight, f"goal on {self.bone}"))


def orientation_residual(rotation_goal: np.ndarray, rotation_now: np.ndarray) -> np.ndarray:
    """(..., 3) ``log(R_goal R_now^T)`` for (..., 3, 3) arrays."""
    return rotation_log(np.matmul(rotation_goal, rotation_now.swapaxes(-1, -2)))


def orientation_jacobian(axes: np.ndarray, residual: np.ndarray, depends: np.ndarray,
                         is_rotation: np.ndarray) -> np.ndarray:
    """The solver's Jacobian of several orientation residuals.

    Args:
        axes: (F, n, 3) world axes of the moving DOFs.
        residual: (F, m, 3) current residuals e.
        depends: (m, n) 1 where DOF j turns goal i's bone, 0 where not, -1 where it turns
            the rest of the body about it (see `ikviewer.ik.driver`, the anchor).
        is_rotation: (n,) bool.

    Returns:
        (F, m, 3, n): ``depends * J_r^-1(e) w_j`` for rotation DOFs, 0 for translations.
    """
    mask = depends * is_rotation[None, :]  # (m, n)
    columns = axes.swapaxes(-1, -2)[:, None] * mask[None, :, None, :]  # (F, m, 3, n)
    return np.matmul(right_jacobian_inverse(residual), columns)
