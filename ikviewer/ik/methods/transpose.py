"""Jacobian transpose: dq = alpha J^T e with the optimal alpha = <e, J J^T e> / |J J^T e|^2."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ikviewer.ik.methods.base import MethodInfo, StackedSystem

if TYPE_CHECKING:
    from ikviewer.ik.params import GoalParams


class TransposeMethod:
    """Gradient descent on the squared weighted error with the step that is optimal for the
    linearized motion: cheap and never singular, but only linearly (slowly) convergent."""

    clamps_each_dof = False

    def update(self, system: StackedSystem, params: GoalParams) -> np.ndarray:
        """(F, n) the transpose step."""
        jacobian, error = system.jacobian, system.error
        gradient = np.matmul(error[:, None, :], jacobian)[:, 0]  # (F, n)
        motion = np.matmul(jacobian, gradient[..., None])[..., 0]  # (F, k)
        norm_sq = np.sum(motion * motion, axis=-1)
        alpha = np.where(norm_sq > 1e-300, np.sum(error * motion, axis=-1)
                         / np.maximum(norm_sq, 1e-300), 0.0)
        return params.step * alpha[:, None] * gradient


METHOD = MethodInfo(
    name="transpose", label="Jacobian transpose",
    tooltip="alpha Jt e with the optimal alpha: no inversion, never singular, but slow "
            "(many iterations).",
    parameters=(), order=3, factory=TransposeMethod)
