"""Selectively damped least squares (Buss & Kim 2005), with one block per goal part.

For each singular triple (sigma_i, u_i, v_i) of J: the pseudo-inverse response is
phi_i = sigma_i^-1 (u_i . e) v_i. N_i = sum over blocks l of |u_i restricted to l| measures
how far the effectors move per unit of that response, M_i = sigma_i^-1 sum_j |v_ji| sum_l
rho_lj (rho_lj = |column j of block l|) bounds how far they would move were the joints to act
independently. The allowed angle is gamma_i = min(1, N_i / M_i) gamma_max; phi_i is clamped
to it (max-abs), and the sum to gamma_max (``params.max_angle_step_deg``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ikviewer.ik.methods.base import MethodInfo, StackedSystem, scale_to_cap

if TYPE_CHECKING:
    from ikviewer.ik.params import GoalParams


class SDLSMethod:
    """Buss & Kim's SDLS; singular values under ``pinv_tolerance * sigma_max`` skipped."""

    clamps_each_dof = False

    def update(self, system: StackedSystem, params: GoalParams) -> np.ndarray:
        """(F, n) the SDLS step."""
        jacobian, error = system.jacobian, system.error
        frames, k, n = jacobian.shape
        u, sigma, vt = np.linalg.svd(jacobian, full_matrices=False)  # (F,k,r) (F,r) (F,r,n)
        gamma_max = math.radians(params.max_angle_step_deg)
        top = sigma[:, :1]
        keep = (sigma > np.maximum(params.pinv_tolerance * top, 1e-300))
        inverse = np.where(keep, 1.0 / np.where(keep, sigma, 1.0), 0.0)
        n_blocks = len(system.blocks)
        blocks_u = u.reshape(frames, n_blocks, 3, -1) if k == 3 * n_blocks else u[:, None]
        blocks_j = jacobian.reshape(frames, n_blocks, 3, n) if k == 3 * n_blocks \
            else jacobian[:, None]
        n_i = np.sqrt(np.sum(blocks_u * blocks_u, axis=2)).sum(axis=1)  # (F, r)
        rho = np.sqrt(np.sum(blocks_j * blocks_j, axis=2)).sum(axis=1)  # (F, n)
        m_i = inverse * np.matmul(np.abs(vt), rho[..., None])[..., 0]  # (F, r)
        gain = np.minimum(1.0, np.divide(n_i, m_i, out=np.ones_like(m_i), where=m_i > 0.0))
        gamma = gamma_max * gain
        alpha = np.matmul(error[:, None, :], u)[:, 0]  # (F, r)
        phi = (alpha * inverse)[..., None] * vt  # (F, r, n)
        largest = np.abs(phi).max(axis=-1)
        scale = np.divide(gamma, largest, out=np.ones_like(gamma), where=largest > gamma)
        scale = np.where(keep, scale, 0.0)
        delta = np.matmul(scale[:, None, :], phi)[:, 0]
        return params.step * scale_to_cap(delta, gamma_max)


METHOD = MethodInfo(
    name="sdls", label="Selectively damped LS",
    tooltip="Buss & Kim 2005: damping per singular direction, per goal; no lambda to tune, "
            "one SVD per iteration.",
    parameters=("pinv_tolerance",), order=2, factory=SDLSMethod)
