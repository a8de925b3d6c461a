"""Damped least squares: dq = J^T (J J^T + lambda^2 I)^-1 e (Wampler; Nakamura & Hanafusa)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ikviewer.ik.methods.base import MethodInfo, StackedSystem

if TYPE_CHECKING:
    from ikviewer.ik.params import GoalParams


def _solve_3x3(normal: np.ndarray, rhs: np.ndarray) -> np.ndarray | None:
    """Solve one symmetric 3x3 system by cofactors in plain floats (several times cheaper
    than np.linalg.solve at this size); None when singular to working precision."""
    (a, b, c), (_, d, e), (_, _, f) = normal.tolist()
    r0, r1, r2 = rhs.tolist()
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    scale = max(abs(a), abs(d), abs(f))
    if not det > 1e-14 * scale * scale * scale:  # (products overflow to inf; ** raises)
        return None
    return np.array([(c00 * r0 + c01 * r1 + c02 * r2) / det,
                     (c01 * r0 + c11 * r1 + c12 * r2) / det,
                     (c02 * r0 + c12 * r1 + c22 * r2) / det])


def damped_solve(jacobian: np.ndarray, error: np.ndarray, damping: float) -> np.ndarray:
    """(F, n) ``J^T (J J^T + damping^2 I)^-1 e``; the minimum-norm answer if singular."""
    if jacobian.shape[0] == 1 and jacobian.shape[1] == 3:  # one frame, one position goal
        j = jacobian[0]
        normal = np.dot(j, j.T)
        weights = _solve_3x3(normal + (damping * damping) * np.eye(3), error[0])
        if weights is not None:
            return np.dot(weights, j)[None]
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
