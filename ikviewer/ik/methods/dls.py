"""Damped least squares: dq = J^T (J J^T + lambda^2 I)^-1 e (Wampler; Nakamura & Hanafusa)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ikviewer.ik.methods.base import MethodInfo, StackedSystem, gram, solve_each
from ikviewer.kinematics.rotations import stack_last

if TYPE_CHECKING:
    from ikviewer.ik.params import GoalParams


_REGULAR = np.ones(1, dtype=bool)
_REGULAR.flags.writeable = False


def _cofactors(a, b, c, d, e, f):
    """The cofactors and determinant of the symmetric [[a, b, c], [b, d, e], [c, e, f]]; the
    same operations in the same order for Python floats (one frame) and numpy arrays (many),
    so both give the same bits (as do the solves below)."""
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    return (c00, c01, c02, c11, c12, c22), a * c00 + b * c01 + c * c02


def _combine(cofactors, det, r0, r1, r2):
    """The solution for the right-hand side (r0, r1, r2), from `_cofactors`' answer."""
    c00, c01, c02, c11, c12, c22 = cofactors
    return ((c00 * r0 + c01 * r1 + c02 * r2) / det, (c01 * r0 + c11 * r1 + c12 * r2) / det,
            (c02 * r0 + c12 * r1 + c22 * r2) / det)


def _solve_3x3(normal: np.ndarray, rhs: np.ndarray, damping_sq) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    """(F, 3) solutions of (F, 3, 3) symmetric systems plus damping_sq on the diagonal, by
    cofactors (several times cheaper than np.linalg.solve at this size), and (F,) where
    they are regular to working precision (elsewhere the solution is not to be used)."""
    if normal.shape[0] == 1:  # plain floats
        (a, b, c), (_, d, e), (_, _, f) = normal[0].tolist()
        dd = float(np.asarray(damping_sq).reshape(-1)[0])
        a, d, f = a + dd, d + dd, f + dd
        cofactors, det = _cofactors(a, b, c, d, e, f)
        scale = max(abs(a), abs(d), abs(f))
        if not det > 1e-14 * scale * scale * scale:  # (products overflow to inf; ** raises)
            return np.zeros((1, 3)), np.zeros(1, dtype=bool)
        return np.array([_combine(cofactors, det, *rhs[0].tolist())]), _REGULAR
    a, b, c = normal[:, 0, 0] + damping_sq, normal[:, 0, 1], normal[:, 0, 2]
    d, e, f = normal[:, 1, 1] + damping_sq, normal[:, 1, 2], normal[:, 2, 2] + damping_sq
    cofactors, det = _cofactors(a, b, c, d, e, f)
    scale = np.maximum(np.maximum(np.abs(a), np.abs(d)), np.abs(f))
    with np.errstate(all="ignore"):
        regular = det > 1e-14 * scale * scale * scale
        weights = stack_last(*_combine(cofactors, det, rhs[:, 0], rhs[:, 1], rhs[:, 2]))
    return weights, regular


def damped_solve(jacobian: np.ndarray, error: np.ndarray, damping: float | np.ndarray
                 ) -> np.ndarray:
    """(F, n) ``J^T (J J^T + damping^2 I)^-1 e``, `damping` one value or (F,); the
    minimum-norm answer if singular. Every frame's answer is the same whatever the batch."""
    normal = gram(jacobian)
    damping_sq = damping * damping
    per_frame = isinstance(damping_sq, np.ndarray) and damping_sq.ndim == 1
    k = normal.shape[-1]
    if k == 3:  # one position goal: by cofactors
        weights, regular = _solve_3x3(normal, error, damping_sq)
        if not np.logical_and.reduce(regular):
            rows = ~regular
            again = normal[rows]
            again[:, np.arange(3), np.arange(3)] += damping_sq[rows][:, None] if per_frame \
                else damping_sq
            weights[rows] = solve_each(again, error[rows])
    else:
        diagonal = np.arange(k)
        normal[:, diagonal, diagonal] += damping_sq[:, None] if per_frame else damping_sq
        weights = solve_each(normal, error)
    return np.matmul(weights[:, None, :], jacobian)[:, 0]


class DLSMethod:
    """Damped least squares with lambda = ``params.damping * reach`` (length units).

    The damping keeps the step bounded near singular poses (a straight arm) where the
    pseudo-inverse blows up, at the price of slower convergence along weak directions. With
    ``params.adaptive_damping`` lambda is at most the size of the (weighted) error, so it
    fades as the goals come near and the last iterations converge like Gauss-Newton's
    (Levenberg-Marquardt's rule of damping in proportion to the residual).
    """

    clamps_each_dof = False

    def update(self, system: StackedSystem, params: GoalParams) -> np.ndarray:
        """(F, n) the damped least-squares step."""
        damping = params.damping * system.length_scale
        if params.adaptive_damping:  # lambda = min(damping x reach, |e|) per frame
            size = np.sqrt(np.add.reduce(system.error * system.error, axis=1))
            damping = np.minimum(damping, size)
            if damping.shape[0] == 1:
                damping = float(damping[0])
        delta = damped_solve(system.jacobian, system.error, damping)
        return delta if params.step == 1.0 else params.step * delta


METHOD = MethodInfo(
    name="dls", label="Damped least squares",
    tooltip="Jt (J Jt + lambda^2 I)^-1 e: robust near singular poses (straight arms); "
            "lambda = damping x reach. The default.",
    parameters=("damping",), order=1, factory=DLSMethod)
