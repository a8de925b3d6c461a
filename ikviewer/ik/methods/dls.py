"""Damped least squares: dq = J^T (J J^T + lambda^2 I)^-1 e (Wampler; Nakamura & Hanafusa)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ikviewer.ik.methods.base import MethodInfo, StackedSystem

if TYPE_CHECKING:
    from ikviewer.ik.params import GoalParams


def damped_solve(jacobian: np.ndarray, error: np.ndarray, damping: float) -> np.ndarray:
    """(F, n) ``J^T (J J^T + damping^2 I)^-1 e``; the minimum-norm answer if singular."""
    normal = np.matmul(jacobian, np.swapaxes(jacobian, -1, -2))
    k = normal.shape[-1]
    diagonal = np.arange(k)
    normal[:, diagonal, diagonal] += damping * damping
    try:
        weights = np.linalg.solve(normal, error[..., None])
    except np.linalg.LinAlgError:  # no damping at a singular pose
        weights = np.matmul(np.linalg.pinv(normal, hermitian=True), error[..., None])
    return np.matmul(np.swapaxes(jacobian, -1, -2), weights)[..., 0]


class DLSMethod:
    """Damped least squares with lambda = ``params.damping * reach`` (length units).

    The damping keeps the step bounded near singular poses (a straight arm) where the
    pseudo-inverse blows up, at the price of slower convergence along weak directions.
    """

    clamps_each_dof = False

    def update(self, system: StackedSystem, params: GoalParams) -> np.ndarray:
        """(F, n) the damped least-squares step."""
        delta = damped_solve(system.jacobian, system.error, params.damping * system.length_scale)
        return delta if params.step == 1.0 else params.step * delta


METHOD = MethodInfo(
    name="dls", label="Damped least squares",
    tooltip="Jt (J Jt + lambda^2 I)^-1 e: robust near singular poses (straight arms); "
            "lambda = damping x reach. The default.",
    parameters=("damping",), order=1, factory=DLSMethod)
