"""Cyclic coordinate descent, cycling over the goals: one sweep per goal per iteration.

For each goal with a position part (targets and pins), in turn, the DOFs on its path are
visited from the bone outwards-in (distal first); each rotation DOF turns by the angle that
best aligns, in the plane normal to its world axis, the goal's tip with its target as seen
from the pivot; a translation DOF moves by the projection of the error on its direction. For
an orientation part (orientation and pose goals, pose pins), each DOF on the path turns by
the angle about its axis that best aligns the bone's rotation with the goal's (exact: with
E = R_goal G^T, t = atan2(w . vee(E - E^T), tr E - w^T E w)); a pose goal's DOFs turn by
the angle that serves both parts at once. Every move is applied rigidly to the tips of all
goals below that DOF, and each DOF's accumulated change stays within its limits and the
angle cap. One linearization serves the whole sweep (axes and pivots of DOFs not yet visited
do not change when visiting a chain from its distal end); the driver's acceptance test catches
the cases where several goals share DOFs and the sweep overshoots.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ikviewer.ik.goals.position import cross
from ikviewer.ik.methods.base import MethodInfo, StackedSystem
from ikviewer.kinematics.rotations import rotation_exp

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
        error = rotation_exp(g.rotation_error)  # (F, mo, 3, 3) E = R_goal G^T, kept exact
        mp = tips.shape[1]
        step = params.step
        paired = {int(o) for o in g.partner if o >= 0}
        half_scale_sq = 0.5 * g.orientation_scale * g.orientation_scale
        for goal in range(mp + error.shape[1]):
            is_position = goal < mp
            if not is_position and goal - mp in paired:
                continue  # swept together with its position part
            partner = int(g.partner[goal]) if is_position else -1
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
                    # the turn about w that best aligns G with the goal: with E = R_goal G^T,
                    # maximise trace(E R(w, -t)): t = atan2(w . vee(E - E^T), tr E - w^T E w)
                    amount = step * np.arctan2(*_alignment(error[:, goal - mp], w))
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
                    if partner >= 0:  # a pose: the turn that best serves both parts, an
                        # angle a weighing like the distance a * orientation_scale
                        sine, cosine = _alignment(error[:, partner], w)
                        cos_part = cos_part + half_scale_sq * cosine
                        sin_part = sin_part + half_scale_sq * sine
                    amount = step * np.arctan2(sin_part, cos_part)
                amount = np.where(active, np.clip(amount, low, high), 0.0)
                self._move(g, tips, error, j, amount)
                delta[:, j] += amount
        return delta

    @staticmethod
    def _move(g, tips: np.ndarray, error: np.ndarray, j: int, amount: np.ndarray) -> None:
        """Apply DOF j's change (F,) to every goal's tip and error rotation, in place."""
        axis = g.axes[:, j]
        for sign in (1.0, -1.0):
            moved = g.position_depends[:, j] == sign
            if moved.any():
                if g.is_rotation[j]:
                    tips[:, moved] = _rotate(tips[:, moved], g.pivots[:, j], axis * sign, amount)
                else:
                    tips[:, moved] += (amount[:, None] * axis * sign)[:, None]
            turned = g.rotation_depends[:, j] == sign
            if turned.any() and g.is_rotation[j]:  # G' = R(s w, t) G, so E' = E R(s w, -t)
                undo = rotation_exp((-sign * amount)[:, None] * axis)  # (F, 3, 3)
                error[:, turned] = np.matmul(error[:, turned], undo[:, None])


def _alignment(error: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sin, cos) coefficients of trace(E R(w, -t)) in t, for E (F, 3, 3) and w (F, 3):
    the turn t = atan2(sin, cos) about w best aligns the bone with its goal."""
    skew = np.stack([error[:, 2, 1] - error[:, 1, 2], error[:, 0, 2] - error[:, 2, 0],
                     error[:, 1, 0] - error[:, 0, 1]], axis=-1)
    along = np.einsum("fi,fij,fj->f", axis, error, axis)
    trace = error[:, 0, 0] + error[:, 1, 1] + error[:, 2, 2]
    return np.sum(axis * skew, axis=-1), trace - along


METHOD = MethodInfo(
    name="ccd", label="Cyclic coordinate descent",
    tooltip="One joint at a time, from the hand inwards, each turned to point at the target; "
            "cycles over the goals. Cheap iterations, no matrix; orientations by their "
            "component along each axis.",
    parameters=(), order=4, factory=CCDMethod)
