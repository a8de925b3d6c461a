"""Centre-of-mass goal: the whole skeleton's centre of mass at a point, along chosen axes.

**Mass model** (`bone_masses`): each bone's mass is proportional to its length and sits at
its midpoint ``(start + tip) / 2``; a bone of length zero has none. A problem's ``masses``
(``{"bone": m}``) replaces the masses of the bones it lists; the unlisted ones keep the
length rule scaled to the same units: mass = length times (the listed masses' sum / the
listed bones' lengths' sum), or times 1 when the listed bones have no length. The centre
of mass is ``c = sum m_i mid_i / M``.

Residual: ``(T - c)`` restricted to the goal's axes (two or three of x, y, z; default the
two horizontal axes of the file's up axis), file units; reached when its length is at most
epsilon. Jacobian (``J = dc/dq``, the position goal's sign): a rotation DOF j turning about
world axis w_j through p_j moves every bone it carries (``S_j``), so ``dc/dq_j = w_j x
(sum_{S_j} m_i mid_i - M_{S_j} p_j) / M``; a translation ``M_{S_j} w_j / M``. With an
anchor (see `ikviewer.ik.driver`) the bones a DOF turns about the anchor count with -1.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ikviewer.errors import GoalError
from ikviewer.ik.goals.base import GoalKind, Residual, TermContext, check_point, check_weight
from ikviewer.ik.goals.position import cross
from ikviewer.model.skeleton import Skeleton

AXIS_LETTERS = "xyz"


def check_axes(axes: object, where: str) -> str:
    """Two or three distinct letters of x, y, z, in xyz order, else `GoalError`."""
    if not isinstance(axes, str) or not 2 <= len(axes) <= 3 or \
            len(set(axes)) != len(axes) or not set(axes) <= set(AXIS_LETTERS):
        raise GoalError(f"{where}: axes must be two or three of x, y, z (as \"xz\" or "
                        f"\"xyz\"), got {axes!r}")
    return "".join(c for c in AXIS_LETTERS if c in axes)


def horizontal_axes(up_axis: str) -> str:
    """The two axes other than `up_axis` ("y" -> "xz")."""
    if up_axis not in AXIS_LETTERS:
        raise GoalError(f"up axis must be x, y or z, got {up_axis!r}")
    return "".join(c for c in AXIS_LETTERS if c != up_axis)


def check_masses(skeleton: Skeleton, masses: Mapping[str, float] | None, where: str = "masses"
                 ) -> dict[str, float]:
    """The masses as a {bone: float} dict, else `GoalError` (unknown bone, not a finite
    number >= 0)."""
    if masses is None:
        return {}
    if not isinstance(masses, Mapping):
        raise GoalError(f"{where}: expected an object {{\"bone\": mass}}, got {masses!r}")
    out = {}
    for name, value in masses.items():
        if not isinstance(name, str) or not skeleton.has_bone(name):
            raise GoalError(f"{where}.{name}: unknown bone {name!r} in skeleton "
                            f"{skeleton.name!r}")
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or \
                not math.isfinite(float(value)):
            raise GoalError(f"{where}.{name}: expected a finite number, got {value!r}")
        if value < 0:
            raise GoalError(f"{where}.{name}: a mass must be >= 0, got {value!r}")
        out[name] = float(value)
    return out


def bone_masses(skeleton: Skeleton, masses: Mapping[str, float] | None = None) -> np.ndarray:
    """(n_bones,) the mass model's masses (see the module docstring)."""
    given = check_masses(skeleton, masses)
    lengths = np.array([b.length for b in skeleton.bones], dtype=float)
    listed = np.array([b.name in given for b in skeleton.bones])
    listed_length = float(lengths[listed].sum())
    scale = sum(given.values()) / listed_length if listed_length > 0.0 else 1.0
    out = lengths * scale
    for name, value in given.items():
        out[skeleton.index(name)] = value
    if not out.sum() > 0.0:
        raise GoalError("masses: the skeleton's total mass is zero")
    return out


def centre_of_mass(start: np.ndarray, tip: np.ndarray, masses: np.ndarray) -> np.ndarray:
    """(..., 3) the centre of mass of bones with (..., nb, 3) starts and tips."""
    middle = 0.5 * (start + tip)
    return np.einsum("b,...bi->...i", masses, middle) / masses.sum()


@dataclass(frozen=True, eq=False)
class ComGoal:
    """The centre of mass at `target_world` (3,) along `axes` (None: the horizontal ones)."""

    target_world: np.ndarray
    axes: str | None = None
    weight: float = 1.0

    kind = GoalKind.COM
    bone = None
    has_position = False
    has_orientation = False
    angular = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "target_world", check_point(self.target_world, "com goal"))
        if self.axes is not None:
            object.__setattr__(self, "axes", check_axes(self.axes, "com goal"))
        object.__setattr__(self, "weight", check_weight(self.weight, "com goal"))

    def check(self, skeleton: Skeleton, where: str) -> None:
        """Nothing to check against a skeleton."""

    def term(self, skeleton: Skeleton, context: TermContext) -> ComTerm:
        """This goal's rows for a problem (its axes resolved by `build_problem`)."""
        return ComTerm(self.axes or "xz", context)


class ComTerm:
    """A centre-of-mass goal's rows (see the module docstring)."""

    angular = False

    def __init__(self, axes: str, context: TermContext) -> None:
        self.select = np.array([AXIS_LETTERS.index(c) for c in axes], dtype=int)
        self.n_rows = self.select.size
        self.masses = context.masses  # (nb,)
        self.total = float(self.masses.sum())
        weighted = self.masses[:, None] * context.masks  # (nb, n)
        self.carried = weighted  # m_i * mask[i, j]
        self.carried_mass = weighted.sum(axis=0)  # (n,)
        self.is_rotation = context.is_rotation
        self.epsilon = context.epsilon

    def residual(self, frames, target: np.ndarray, position_target: np.ndarray) -> Residual:
        com = centre_of_mass(frames.start, frames.tip, self.masses)
        rows = (target - com)[:, self.select]
        measure = np.sqrt(np.einsum("lk,lk->l", rows, rows))
        return Residual(rows, measure, measure <= self.epsilon)

    def jacobian(self, frames, axes: np.ndarray, pivots: np.ndarray, target: np.ndarray
                 ) -> np.ndarray:
        middle = 0.5 * (frames.start + frames.tip)  # (L, nb, 3)
        moment = np.einsum("bj,lbi->lji", self.carried, middle)  # (L, n, 3)
        lever = moment - self.carried_mass[None, :, None] * pivots
        motion = np.where(self.is_rotation[:, None], cross(axes, lever),
                          self.carried_mass[:, None] * axes) / self.total  # (L, n, 3)
        return motion[:, :, self.select].swapaxes(-1, -2)
