"""What a method sees (`StackedSystem`) and what it is (`Method`, `MethodInfo`).

Every method works on the stacked, weighted system of all goal rows at once, batched over F
frames: find dq (F, n) with ``J dq ~ e``. The driver adds joint limits, the angle cap, the
posture (null space), the step trust and the acceptance test around it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np

if TYPE_CHECKING:
    from ikviewer.ik.params import GoalParams


class Geometry(NamedTuple):
    """What a geometric method (CCD) needs beyond the Jacobian, for F frames.

    Attributes:
        axes: (F, n, 3) world axes of the moving DOFs (already stiffness-free).
        pivots: (F, n, 3) their pivots.
        is_rotation: (n,) bool.
        tips: (F, mp, 3) tips of the goals with a position part.
        targets: (F, mp, 3) where those tips should be.
        position_depends: (mp, n) bool.
        rotation_error: (F, mo, 3) orientation residuals (radians).
        rotation_depends: (mo, n) bool.
        weights: (F, mp + mo) goal weights (0 = inactive), position parts first.
        delta_low: (F, n) lowest change each DOF may make (limits and cap).
        delta_high: (F, n) highest change.
        order: per goal part (positions first), the DOFs to visit, in order.
        partner: (mp,) for each position part, the index of the same goal's orientation part
            among the orientation parts (pose goals, pose pins), or -1.
        orientation_scale: file units per radian (how an angle weighs against a distance).

    The depends arrays are signed: 1 where the DOF moves the goal's bone about the DOF's axis,
    -1 where it moves it about the opposite axis (the body turning about an anchored bone),
    0 where it does not move it.
    """

    axes: np.ndarray
    pivots: np.ndarray
    is_rotation: np.ndarray
    tips: np.ndarray
    targets: np.ndarray
    position_depends: np.ndarray
    rotation_error: np.ndarray
    rotation_depends: np.ndarray
    weights: np.ndarray
    delta_low: np.ndarray
    delta_high: np.ndarray
    order: list
    partner: np.ndarray
    orientation_scale: float


class StackedSystem(NamedTuple):
    """The weighted goal rows of one iteration.

    Attributes:
        jacobian: (F, k, n) weighted Jacobian (columns of DOFs held by limits are zero).
        error: (F, k) weighted residual (file units; orientation rows scaled to lengths).
        length_scale: the problem's reach (file units), the scale of DLS damping.
        blocks: row slices of the goals' parts (3 rows each), for per-effector methods.
        geometry: for CCD, else None.
    """

    jacobian: np.ndarray
    error: np.ndarray
    length_scale: float
    blocks: tuple[slice, ...]
    geometry: Geometry | None = None


class Method(Protocol):
    """One update rule on the stacked system. One class per file in this package."""

    clamps_each_dof: bool
    """True when `update` keeps each DOF within the geometry's delta bounds itself (CCD)."""

    def update(self, system: StackedSystem, params: GoalParams) -> np.ndarray:
        """(F, n) the change of the DOFs, ``params.step`` applied; finite."""
        ...


@dataclass(frozen=True)
class MethodInfo:
    """A method's registration: its name, label, tooltip, the parameters it reads, a factory.

    Attributes:
        name: the value used on the command line and in files (``"dls"``).
        label: the name shown in the viewer.
        tooltip: one or two sentences for the viewer.
        parameters: the `GoalParams` fields this method reads beyond the common ones.
        order: position in lists (ascending).
        factory: builds the `Method`.
    """

    name: str
    label: str
    tooltip: str
    parameters: tuple[str, ...]
    order: int
    factory: type


def gram(jacobian: np.ndarray) -> np.ndarray:
    """(F, k, k) ``J J^T`` of (F, k, n) Jacobians. The transpose is copied to contiguous
    memory first: numpy's stacked matmul with a transposed operand falls back to a plain loop
    that is ~15-20x slower at the sizes of a whole-pose key (k = 84, n = 62: 0.5 s against 37
    ms for 121 frames). Each frame's answer still does not depend on the batch."""
    return np.matmul(jacobian, np.ascontiguousarray(jacobian.swapaxes(-1, -2)))


def scale_to_cap(delta: np.ndarray, limit: float) -> np.ndarray:
    """(F, n) rows of `delta` scaled down so that no entry exceeds `limit` in size."""
    largest = np.max(np.abs(delta), axis=-1, keepdims=True, initial=0.0)
    return delta * np.minimum(1.0, limit / np.maximum(largest, 1e-300))


try:  # numpy's own batched LAPACK solve, without np.linalg.solve's Python-level checks
    from numpy.linalg import _umath_linalg

    _GUFUNC_SOLVE = _umath_linalg.solve
except (ImportError, AttributeError):  # pragma: no cover (another numpy)
    _GUFUNC_SOLVE = None


def solve_each(normal: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """(F, k) solutions of (F, k, k) systems; frame by frame with the pseudo-inverse where
    singular (so a frame's answer never depends on the others in the batch)."""
    if _GUFUNC_SOLVE is not None:
        with np.errstate(all="ignore"):  # a singular frame gives NaN, handled below
            out = _GUFUNC_SOLVE(normal, rhs[..., None], signature="dd->d")[..., 0]
        if np.isfinite(np.add.reduce(out, axis=None)):
            return out
        for i in np.nonzero(~np.isfinite(out).all(axis=-1))[0]:
            out[i] = np.linalg.pinv(normal[i], hermitian=True) @ rhs[i]
        return out
    try:
        return np.linalg.solve(normal, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:  # no damping at a singular pose
        out = np.empty(rhs.shape)
        for i in range(rhs.shape[0]):
            try:
                out[i] = np.linalg.solve(normal[i], rhs[i])
            except np.linalg.LinAlgError:
                out[i] = np.linalg.pinv(normal[i], hermitian=True) @ rhs[i]
        return out
