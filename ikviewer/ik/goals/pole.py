"""Pole goal: a limb's bend direction (its knee or elbow) turned towards a point.

The goal's bone is the middle bone of a limb: with P the start of its parent bone (the hip),
K its own start (the knee) and E its tip (the ankle), the limb's axis is ``a = (E - P) / |E -
P|`` and its bend direction K's offset from the line P-E. The residual is the signed angle,
about ``a``, from the bend direction to the pole point T's offset from the line::

    k = K - P, t = T - P,  phi = atan2(a . (k x t), k . t - (k . a)(t . a))   (radians)

(the offsets' components along ``a`` drop out of both). One row, ``phi``; reached when
``|phi|`` is at most the angle epsilon. Turning the limb about P-E (the swivel) changes phi
and leaves E where it is, so the goal does not fight the limb's end goal. A straight limb has
no bend direction: its row is 0, and it counts as reached only when every position goal on
the limb's end (the bone or below it) lies at full stretch (at least as far from P as the
straight limb puts its tip). A pole point on the line gives no direction: reached.

Jacobian: ``J = -d phi / d q`` with ``d phi = (X dY - Y dX) / (X^2 + Y^2)`` (X, Y the atan2's
arguments), from the motions of P, K and E (``w_j x (point - pivot_j)``, or ``w_j`` for a
translation) and ``da = (I - a a^T)(dE - dP) / |E - P|``. Exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ikviewer.errors import GoalError
from ikviewer.ik.goals.base import (
    GoalKind,
    LastParts,
    Residual,
    TermContext,
    check_bone,
    check_point,
    check_weight,
)
from ikviewer.ik.goals.position import cross, point_motion
from ikviewer.model.skeleton import Skeleton

_STRAIGHT = 1e-9  # the bend's offset below this fraction of |K - P|: a straight limb


@dataclass(frozen=True, eq=False)
class PoleGoal:
    """`bone` (a limb's middle bone) bent towards the pole point `target_world` (3,)."""

    bone: str
    target_world: np.ndarray
    weight: float = 1.0

    kind = GoalKind.POLE
    has_position = False
    has_orientation = False
    angular = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "bone", check_bone(self.bone, "goal"))
        object.__setattr__(self, "target_world",
                           check_point(self.target_world, f"goal on {self.bone}: pole"))
        object.__setattr__(self, "weight", check_weight(self.weight, f"goal on {self.bone}"))

    def check(self, skeleton: Skeleton, where: str) -> None:
        """GoalError unless the bone is a limb's middle bone (its parent is not the root and
        both have a length)."""
        bone = skeleton.bone(self.bone)
        parent = skeleton.bones[bone.parent] if bone.parent >= 0 else None
        if parent is None or parent.is_root:
            raise GoalError(f"{where}: a pole goal needs a limb's middle bone (a knee or "
                            f"elbow); the parent of {self.bone!r} is the root")
        if parent.length <= 0.0:
            raise GoalError(f"{where}: a pole goal needs a limb's middle bone (a knee or "
                            f"elbow); the parent {parent.name!r} of {self.bone!r} has "
                            "length zero")
        if bone.length <= 0.0:
            raise GoalError(f"{where}: a pole goal needs a limb's middle bone; "
                            f"{self.bone!r} has length zero")

    def term(self, skeleton: Skeleton, context: TermContext) -> PoleTerm:
        """This goal's rows for a problem."""
        b = skeleton.index(self.bone)
        return PoleTerm(context.reduced_index[b],
                        context.reduced_index[skeleton.bones[b].parent], context,
                        context.end_slots.get(b, ()))


class PoleTerm(LastParts):
    """A pole goal's row (see the module docstring)."""

    n_rows = 1
    angular = True

    def __init__(self, bone: int, parent: int, context: TermContext,
                 end_slots: tuple[tuple[int, int], ...]) -> None:
        self.bone, self.parent = bone, parent
        self.mask_hip = context.masks[parent]
        self.mask_limb = context.masks[bone]
        self.is_rotation = context.is_rotation
        self.angle_epsilon = context.angle_epsilon
        self.epsilon = context.epsilon
        self.end_slots = np.array([s for s, _ in end_slots], dtype=int)
        self.end_bones = np.array([b for _, b in end_slots], dtype=int)
        self._last = None

    def _compute(self, frames, target: np.ndarray):
        hip = frames.start[:, self.parent]
        knee = frames.start[:, self.bone]
        end = frames.tip[:, self.bone]
        k, t, r = knee - hip, target - hip, end - hip
        reach = np.sqrt(np.einsum("li,li->l", r, r))
        a = r / np.maximum(reach, 1e-300)[:, None]
        ka, ta = np.einsum("li,li->l", k, a), np.einsum("li,li->l", t, a)
        y = np.einsum("li,li->l", a, cross(k, t))
        x = np.einsum("li,li->l", k, t) - ka * ta
        bend = np.linalg.norm(k - ka[:, None] * a, axis=1)
        off_line = np.linalg.norm(t - ta[:, None] * a, axis=1)
        straight = bend <= _STRAIGHT * np.linalg.norm(k, axis=1)
        on_line = off_line <= 1e-12 * (1.0 + np.linalg.norm(t, axis=1))
        return hip, knee, end, k, t, r, reach, a, ka, ta, x, y, straight, on_line

    def residual(self, frames, target: np.ndarray, position_target: np.ndarray) -> Residual:
        hip, *_, x, y, straight, on_line = self._parts(frames, target)
        phi = np.arctan2(y, x)
        flat = straight | on_line
        rows = np.where(flat, 0.0, phi)[:, None]
        reached = np.abs(phi) <= self.angle_epsilon
        if straight.any():
            if self.end_slots.size:
                goal = position_target[:, self.end_slots]  # (L, s, 3)
                tip = frames.tip[:, self.end_bones]
                far = np.linalg.norm(goal - hip[:, None], axis=2) >= \
                    np.linalg.norm(tip - hip[:, None], axis=2) - self.epsilon
                stretched = far.all(axis=1)
            else:
                stretched = np.zeros(straight.shape, dtype=bool)
            reached = np.where(straight, stretched, reached)
        return Residual(rows, np.abs(phi), reached | on_line)

    def jacobian(self, frames, axes: np.ndarray, pivots: np.ndarray, target: np.ndarray
                 ) -> np.ndarray:
        hip, knee, end, k, t, r, reach, a, ka, ta, x, y, straight, on_line = \
            self._parts(frames, target)
        d_hip = point_motion(axes, pivots, hip, self.mask_hip, self.is_rotation)  # (L, 3, n)
        d_knee = point_motion(axes, pivots, knee, self.mask_limb, self.is_rotation)
        d_end = point_motion(axes, pivots, end, self.mask_limb, self.is_rotation)
        dk, dt, dr = d_knee - d_hip, -d_hip, d_end - d_hip
        dr_along = np.einsum("li,lin->ln", a, dr)
        da = (dr - a[:, :, None] * dr_along[:, None, :]) / np.maximum(reach, 1e-300)[:, None,
                                                                                     None]

        def dot(v: np.ndarray, dv: np.ndarray) -> np.ndarray:
            return np.einsum("li,lin->ln", v, dv)

        dy = dot(cross(k, t), da) + dot(cross(t, a), dk) + dot(cross(a, k), dt)
        dx = dot(t, dk) + dot(k, dt) - (dot(a, dk) + dot(k, da)) * ta[:, None] \
            - ka[:, None] * (dot(a, dt) + dot(t, da))
        size = np.maximum(x * x + y * y, 1e-300)[:, None]
        dphi = (x[:, None] * dy - y[:, None] * dx) / size
        dphi = np.where((straight | on_line)[:, None], 0.0, dphi)
        return -dphi[:, None, :]
