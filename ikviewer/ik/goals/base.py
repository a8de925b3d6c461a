"""What every IK goal is: a bone, a weight, and which rows (position, orientation) it adds.

Goals with rows of their own (pole, aim, centre of mass) carry a target point and build a
`RowTerm` for a problem: its residual rows and their exact Jacobian (see `RowTerm`).

A goal is data: it says what a bone must do. The residual and its exact Jacobian are computed
by the kernels in `position` and `orientation`, batched over frames and over all goals of a
kind at once (fewer numpy calls than one call per goal). `PinGoal` takes its targets from the
start values of the solve; the others carry them.
"""

from __future__ import annotations

import math
from enum import Enum
from typing import NamedTuple, Protocol

import numpy as np

from ikviewer.errors import GoalError

HUGE = 1e12  # coordinates beyond this many file units are refused (as `solve --target`)


class GoalKind(str, Enum):
    """The kinds a goal reports as (the ``kind`` of ``solve --goals`` output)."""

    POSITION = "position"
    ORIENTATION = "orientation"
    POSE = "pose"
    PIN = "pin"
    POLE = "pole"
    AIM = "aim"
    COM = "com"


def check_weight(weight: object, where: str) -> float:
    """A finite weight > 0 as a float, else `GoalError` naming `where`."""
    if isinstance(weight, bool) or not isinstance(weight, (int, float, np.floating)) \
            or not math.isfinite(float(weight)) or float(weight) <= 0.0:
        raise GoalError(f"{where}: weight must be a finite number > 0, got {weight!r}")
    return float(weight)


def check_point(point: object, where: str) -> np.ndarray:
    """A read-only (3,) float array of finite, not huge coordinates, else `GoalError`."""
    if type(point) is np.ndarray and point.shape == (3,) and point.dtype == np.float64:
        a, b, c = point.tolist()  # (the usual case, in scalars: NaN fails every comparison)
        if abs(a) <= HUGE and abs(b) <= HUGE and abs(c) <= HUGE:
            out = point.copy()
            out.setflags(write=False)
            return out
    try:
        out = np.array(point, dtype=float)
    except (TypeError, ValueError):
        raise GoalError(f"{where}: expected 3 numbers, got {point!r}") from None
    if out.shape != (3,):
        raise GoalError(f"{where}: expected 3 numbers, got shape {out.shape}")
    if not np.isfinite(out).all():
        raise GoalError(f"{where}: coordinates must be finite, got {out.tolist()}")
    if np.abs(out).max() > HUGE:
        raise GoalError(f"{where}: coordinates beyond {HUGE:g} file units: {out.tolist()}")
    out.setflags(write=False)
    return out


def check_rotation(matrix: object, where: str, tolerance: float = 1e-6) -> np.ndarray:
    """A read-only (3, 3) proper rotation (orthonormal within `tolerance`, det +1)."""
    try:
        out = np.array(matrix, dtype=float)
    except (TypeError, ValueError):
        raise GoalError(f"{where}: expected a 3x3 matrix, got {matrix!r}") from None
    if out.shape != (3, 3):
        raise GoalError(f"{where}: expected a 3x3 matrix (3 rows of 3), got shape {out.shape}")
    if not np.isfinite(out).all():
        raise GoalError(f"{where}: the matrix must be finite")
    error = float(np.abs(out @ out.T - np.eye(3)).max())
    if error > tolerance:
        raise GoalError(f"{where}: not a rotation matrix (R R^T differs from I by {error:.3g}, "
                        f"more than {tolerance:g})")
    if np.linalg.det(out) < 0.0:
        raise GoalError(f"{where}: not a rotation matrix (determinant -1: a reflection)")
    out.setflags(write=False)
    return out


def check_bone(bone: object, where: str) -> str:
    """A non-empty bone name, else `GoalError`."""
    if not isinstance(bone, str) or not bone:
        raise GoalError(f"{where}: bone must be a bone name, got {bone!r}")
    return bone


def check_axis(axis: object, where: str) -> np.ndarray:
    """A read-only unit (3,) direction from a finite non-zero vector, else `GoalError`."""
    out = check_point(axis, where).copy()
    length = float(np.linalg.norm(out))
    if not length > 1e-12:
        raise GoalError(f"{where}: the axis must not be zero, got {out.tolist()}")
    out /= length
    out.setflags(write=False)
    return out


class Residual(NamedTuple):
    """A row term's evaluation for L frames.

    Attributes:
        rows: (L, k) unweighted residual rows (radians for angular terms, file units else).
        measure: (L,) what results report: an angle (radians) or a distance (file units).
        reached: (L,) bool, the goal reached in each frame.
    """

    rows: np.ndarray
    measure: np.ndarray
    reached: np.ndarray


class TermContext(NamedTuple):
    """What a row term needs from the engine that binds it (reduced-model indices).

    Attributes:
        reduced_index: full bone index -> reduced bone index.
        n_reduced: number of reduced bones.
        masks: (nb, n) float, ``masks[b, j]``: how variable j moves bone b's frame: 1 on b's
            path, 0 off it, -1 (with an anchor) when it turns the rest of the body about it.
        is_rotation: (n,) bool per variable.
        epsilon: reach distance, file units.
        angle_epsilon: reach angle, radians.
        end_slots: per full bone index, the position-goal slots (and their reduced bones) on
            that bone or below it (a pole's end goals).
        masses: (nb,) per reduced bone, the mass model's masses (see `goals.com`).
    """

    reduced_index: dict
    n_reduced: int
    masks: np.ndarray
    is_rotation: np.ndarray
    epsilon: float
    angle_epsilon: float
    end_slots: dict
    masses: np.ndarray


class RowTerm(Protocol):
    """A goal's rows in the stacked system, bound to one problem.

    ``angular`` rows are radians (the system multiplies them by the problem's
    ``orientation_scale``, as orientation rows); others are file units. `jacobian` is the
    solver's: solving ``J dq = rows`` reduces the residual, i.e. ``J = -d rows / d q``.
    """

    n_rows: int
    angular: bool

    def residual(self, frames, target: np.ndarray, position_target: np.ndarray
                 ) -> Residual:
        """At the (L,) frames, towards (L, 3) target points; the (L, mp, 3) position
        goals' targets (a pole's end goals)."""
        ...

    def jacobian(self, frames, axes: np.ndarray, pivots: np.ndarray, target: np.ndarray
                 ) -> np.ndarray:
        """(L, n_rows, n) at the frames, with the variables' (L, n, 3) world axes and
        pivots."""
        ...


class LastParts:
    """The parts a row term's residual computed, kept for its Jacobian at the same evaluation.

    A term's `residual` and `jacobian` are called on the same `frames` object and target; the
    subclass's `_compute(frames, target)` runs once for both. Call `_parts` from each.
    """

    _last: tuple | None = None  # (frames, target bytes, parts)

    def _compute(self, frames, target: np.ndarray):
        raise NotImplementedError

    def _parts(self, frames, target: np.ndarray):
        key = target.tobytes()
        last = self._last
        if last is not None and last[0] is frames and last[1] == key:
            return last[2]
        parts = self._compute(frames, target)
        self._last = (frames, key, parts)
        return parts
