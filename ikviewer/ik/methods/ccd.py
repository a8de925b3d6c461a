"""Cyclic coordinate descent, cycling over the goals: one sweep per goal per iteration.

For each goal with a position part (targets and pins), in turn, the DOFs on its path are
visited from the bone outwards-in (distal first); each rotation DOF turns by the angle that
best aligns, in the plane normal to its world axis, the goal's tip with its target as seen
from the pivot; a translation DOF moves by the projection of the error on its direction. For
an orientation part (orientation and pose goals, pose pins), each DOF on the path turns by the
component of the rotation error along its axis. Every move is applied rigidly to the tips of
all goals below that DOF, and each DOF's accumulated change stays within its limits and the
angle cap. One linearization serves the whole sweep (axes and pivots of DOFs not yet visited
do not change when visiting a chain from its distal end); the driver's acceptance test catches
the cases where several goals share DOFs and the sweep overshoots.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ikviewer.ik.goals.position import cross
from ikviewer.ik.methods.base import MethodInfo, StackedSystem

if TYPE_CHECKING:
    from ikviewer.ik.params import GoalParams


def _rotate(points: np.ndarray, pivot: np.ndarray, axis: np.ndarray,
            angle: np.ndarray) -> np.ndarray:
    """(F, m, 3) points turned by angle (F,) about axis (F, 3) through pivot (F, 3)."""
    r = points - pivot[:, None]
    a = axis[:, None]
    c, s = np.cos(angle)[:, None, None], np.sin(angle)[:, None, None]
    along = np.sum(r * a, axis=-1, keepdims=True)
    return pivot[:, None] + r * c + cross(a, r) * s + a * along * (1.0 - c)


class CCDMethod:
    """CCD; ``step`` scales each joint's turn, clamped to the geometry's delta bounds."""

    clamps_each_dof = True

    def update(self, system: StackedSystem, params: GoalParams) -> np.ndarray:
        """(F, n) the DOF changes of one cycle over the goals."""
        g = system.geometry
        assert g is not None, "CCD needs the geometry"
        frames, n = g.delta_low.shape
        delta = np.zeros((frames, n))
        tips = g.tips.copy()
        rot_error = g.rotation_error.copy()
        mp = tips.shape[1]
        step = params.step
        for goal in range(mp + rot_error.shape[1]):
            is_position = goal < mp
            signs = g.position_depends[goal] if is_position else g.rotation_depends[goal - mp]
            active = g.weights[:, goal] > 0.0
            if not active.any():
                continue
            for j in g.order[goal]:
                w = g.axes[:, j] * signs[j]  # the axis this DOF turns this goal about
                low, high = g.delta_low[:, j] - delta[:, j], g.delta_high[:, j] - delta[:, j]
                if not is_position:
                    if not g.is_rotation[j]:
                        continue
                    amount = step * np.sum(w * rot_error[:, goal - mp], axis=-1)
                elif not g.is_rotation[j]:
                    amount = step * np.sum(w * (g.targets[:, goal] - tips[:, goal]), axis=-1)
                else:
                    pivot = g.pivots[:, j]
                    r = tips[:, goal] - pivot
                    t = g.targets[:, goal] - pivot
                    r_perp = r - np.sum(r * w, axis=-1, keepdims=True) * w
                    t_perp = t - np.sum(t * w, axis=-1, keepdims=True) * w
                    cos_part = np.sum(r_perp * t_perp, axis=-1)
                    sin_part = np.sum(w * cross(r_perp, t_perp), axis=-1)
                    amount = step * np.arctan2(sin_part, cos_part)
                amount = np.where(active, np.clip(amount, low, high), 0.0)
                self._move(g, tips, rot_error, j, amount)
                delta[:, j] += amount
        return delta

    @staticmethod
    def _move(g, tips: np.ndarray, rot_error: np.ndarray, j: int, amount: np.ndarray) -> None:
        """Apply DOF j's change (F,) to every goal's tip and orientation error, in place."""
        axis = g.axes[:, j]
        for sign in (1.0, -1.0):
            moved = g.position_depends[:, j] == sign
            if moved.any():
                if g.is_rotation[j]:
                    tips[:, moved] = _rotate(tips[:, moved], g.pivots[:, j], axis * sign, amount)
                else:
                    tips[:, moved] += (amount[:, None] * axis * sign)[:, None]
            turned = g.rotation_depends[:, j] == sign
            if turned.any() and g.is_rotation[j]:  # first order: the error shrinks along w
                rot_error[:, turned] -= (amount[:, None] * axis * sign)[:, None]


METHOD = MethodInfo(
    name="ccd", label="Cyclic coordinate descent",
    tooltip="One joint at a time, from the hand inwards, each turned to point at the target; "
            "cycles over the goals. Cheap iterations, no matrix; orientations by their "
            "component along each axis.",
    parameters=(), order=4, factory=CCDMethod)
