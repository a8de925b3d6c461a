"""Moore-Penrose pseudo-inverse via the SVD: dq = J+ e, tiny singular values dropped."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ikviewer.ik.methods.base import MethodInfo, StackedSystem

if TYPE_CHECKING:
    from ikviewer.ik.params import GoalParams


class PinvMethod:
    """The classic pseudo-inverse method (as in the course report).

    Singular values below ``params.pinv_tolerance * sigma_max`` count as zero, so a direction
    the body cannot move in (straight arm, target along it) gets no response instead of an
    enormous one. Near (not at) a singularity the step can still be large; the driver's angle
    cap bounds it.
    """

    clamps_each_dof = False

    def update(self, system: StackedSystem, params: GoalParams) -> np.ndarray:
        """(F, n) the pseudo-inverse step."""
        u, sigma, vt = np.linalg.svd(system.jacobian, full_matrices=False)
        top = sigma[:, :1]
        keep = (sigma > params.pinv_tolerance * top) & (top > 0.0)
        inverse = np.where(keep, 1.0 / np.where(keep, sigma, 1.0), 0.0)
        coefficients = np.matmul(system.error[:, None, :], u)[:, 0] * inverse  # (F, r)
        delta = np.matmul(coefficients[:, None, :], vt)[:, 0]
        return params.step * delta


METHOD = MethodInfo(
    name="pinv", label="Pseudo-inverse",
    tooltip="J+ e by the SVD, singular values under tolerance x sigma_max dropped: fast "
            "convergence, large steps near singular poses (capped).",
    parameters=("pinv_tolerance",), order=0, factory=PinvMethod)
