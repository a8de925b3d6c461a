"""Aim goal: a direction fixed in a bone pointing at a world point (a head that looks at it).

With G the bone's world rotation (as FK defines it), s its start and ``axis`` a unit
direction in the frame of the bone's rest direction (default the bone's own direction), the
bone aims along ``d = G axis``; the line to the point is ``u = (T - s) / |T - s|``. The
residual is the rotation vector carrying d onto u, in world coordinates::

    c = d x u, sigma = |c|, kappa = d . u, theta = atan2(sigma, kappa),  e = (theta / sigma) c

so ``|e| = theta`` (radians): reached when theta is at most the angle epsilon. Three rows.

Jacobian, ``J = -de/dq``: with ``dd = w_j x d`` (rotations on the bone's path), ``du = -(I -
u u^T) ds / |T - s|`` (``ds`` the start's motion), ``dc = dd x u + d x du`` and ``d kappa =
dd . u + d . du``, and since ``sigma^2 + kappa^2 = 1``: ``d(theta / sigma) = h (c . dc) -
d kappa`` with ``h = (kappa sigma - theta) / sigma^3``, so ``de = (theta / sigma) dc + c
(h (c . dc) - d kappa)`` (series for small sigma: ``theta / sigma = 1 + sigma^2 / 6``, ``h =
-2/3 - sigma^2 / 5``). Exact; singular only at theta = pi (any turn axis will do there).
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
    check_axis,
    check_bone,
    check_point,
    check_weight,
)
from ikviewer.ik.goals.position import cross, direction_motion, point_motion
from ikviewer.model.skeleton import Skeleton

_SERIES = 1e-3  # below this sigma (and theta < pi / 2) the series for theta / sigma and h


@dataclass(frozen=True, eq=False)
class AimGoal:
    """`axis` (3,) of `bone` (None: its own direction) pointing at `target_world` (3,)."""

    bone: str
    target_world: np.ndarray
    axis: np.ndarray | None = None
    weight: float = 1.0

    kind = GoalKind.AIM
    has_position = False
    has_orientation = False
    angular = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "bone", check_bone(self.bone, "goal"))
        where = f"goal on {self.bone}"
        object.__setattr__(self, "target_world", check_point(self.target_world,
                                                             f"{where}: aim"))
        if self.axis is not None:
            object.__setattr__(self, "axis", check_axis(self.axis, f"{where}: axis"))
        object.__setattr__(self, "weight", check_weight(self.weight, where))

    def local_axis(self, skeleton: Skeleton, where: str) -> np.ndarray:
        """(3,) the unit axis in the bone's frame: the given one, or the bone's direction."""
        if self.axis is not None:
            return self.axis
        bone = skeleton.bone(self.bone)
        if bone.length <= 0.0 or not np.linalg.norm(bone.direction) > 0.0:
            raise GoalError(f"{where}: {self.bone!r} has length zero, so it has no direction "
                            "to aim; give an \"axis\"")
        return bone.direction / np.linalg.norm(bone.direction)

    def check(self, skeleton: Skeleton, where: str) -> None:
        """GoalError when the bone has no axis to aim."""
        self.local_axis(skeleton, where)

    def term(self, skeleton: Skeleton, context: TermContext) -> AimTerm:
        """This goal's rows for a problem."""
        b = skeleton.index(self.bone)
        return AimTerm(context.reduced_index[b], self.local_axis(skeleton, "aim"), context)


class AimTerm(LastParts):
    """An aim goal's rows (see the module docstring)."""

    n_rows = 3
    angular = True

    def __init__(self, bone: int, axis: np.ndarray, context: TermContext) -> None:
        self.bone = bone
        self.axis = np.asarray(axis, dtype=float)
        self.mask = context.masks[bone]
        self.is_rotation = context.is_rotation
        self.angle_epsilon = context.angle_epsilon
        self._last = None

    def _compute(self, frames, target: np.ndarray):
        start = frames.start[:, self.bone]
        d = frames.rotation[:, self.bone] @ self.axis  # (L, 3)
        to = target - start
        distance = np.sqrt(np.einsum("li,li->l", to, to))
        near = distance <= 1e-12
        u = to / np.where(near, 1.0, distance)[:, None]
        c = cross(d, u)
        sigma = np.sqrt(np.einsum("li,li->l", c, c))
        kappa = np.einsum("li,li->l", d, u)
        opposite = (sigma < 1e-12) & (kappa < 0.0)
        if opposite.any():  # (exactly away: any axis at right angles will do)
            side = np.cross(d, np.eye(3)[np.argmin(np.abs(d), axis=1)])
            side /= np.linalg.norm(side, axis=1, keepdims=True)
            c = np.where(opposite[:, None], 1e-12 * side, c)
            sigma = np.where(opposite, 1e-12, sigma)
        theta = np.arctan2(sigma, kappa)
        small = (sigma < _SERIES) & (kappa > 0.0)
        safe = np.where(small, 1.0, sigma)
        s2 = sigma * sigma
        ratio = np.where(small, 1.0 + s2 / 6.0, theta / safe)
        h = np.where(small, -2.0 / 3.0 - s2 / 5.0, (kappa * safe - theta) / safe ** 3)
        return start, d, u, distance, near, c, theta, ratio, h

    def residual(self, frames, target: np.ndarray, position_target: np.ndarray) -> Residual:
        *_, near, c, theta, ratio, _h = self._parts(frames, target)
        rows = np.where(near[:, None], 0.0, ratio[:, None] * c)
        measure = np.where(near, 0.0, theta)
        return Residual(rows, measure, measure <= self.angle_epsilon)

    def jacobian(self, frames, axes: np.ndarray, pivots: np.ndarray, target: np.ndarray
                 ) -> np.ndarray:
        start, d, u, distance, near, c, theta, ratio, h = self._parts(frames, target)
        dd = direction_motion(axes, d, self.mask, self.is_rotation)  # (L, 3, n)
        ds = point_motion(axes, pivots, start, self.mask, self.is_rotation)
        along = np.einsum("li,lin->ln", u, ds)
        du = -(ds - u[:, :, None] * along[:, None, :]) / np.where(near, 1.0, distance)[
            :, None, None]
        dd_t, du_t = dd.swapaxes(-1, -2), du.swapaxes(-1, -2)  # (L, n, 3)
        dc = cross(dd_t, u[:, None, :]) + cross(d[:, None, :], du_t)  # (L, n, 3)
        dkappa = np.einsum("li,lni->ln", u, dd_t) + np.einsum("li,lni->ln", d, du_t)
        dratio = h[:, None] * np.einsum("li,lni->ln", c, dc) - dkappa  # (L, n)
        de = ratio[:, None, None] * dc + dratio[:, :, None] * c[:, None, :]
        de = np.where(near[:, None, None], 0.0, de)
        return -de.swapaxes(-1, -2)
