"""Solver parameters: `GoalParams` for the goals core, `SolverParams` for the chain API.

Both are frozen and validated on construction (`SolverParamsError` names the field); change
them with `dataclasses.replace`. `SolverParams` is the chain API's older spelling (``solver=``
for the method, no angle epsilon) and converts with `SolverParams.goal_params`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from enum import Enum

import numpy as np

from ikviewer.errors import SolverParamsError
from ikviewer.ik.methods import METHODS, MethodName

_POSITIVE = ("step", "epsilon", "max_angle_step_deg", "angle_epsilon_deg")
_NON_NEGATIVE = ("damping", "pinv_tolerance", "stall_progress")
_INTEGERS = (("max_iterations", 1), ("stall_window", 2))
_FLAGS = ("use_limits", "restart_on_stall", "adaptive_damping", "release_limits",
          "bend_straight_limbs")


def _method(value: object) -> Enum:
    try:
        return MethodName(value.value if isinstance(value, Enum) else value)
    except ValueError:
        raise SolverParamsError(
            f"unknown solver {value!r}; choose one of {', '.join(METHODS)}") from None


def _validate(params: object) -> None:
    for f in fields(params):  # type: ignore[arg-type]
        value = getattr(params, f.name)
        if f.name in _POSITIVE + _NON_NEGATIVE:
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise SolverParamsError(f"{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise SolverParamsError(f"{f.name} must be finite, got {value!r}")
            if f.name in _POSITIVE and value <= 0:
                raise SolverParamsError(f"{f.name} must be > 0, got {value!r}")
            if value < 0:
                raise SolverParamsError(f"{f.name} must be >= 0, got {value!r}")
    for name, low in _INTEGERS:
        value = getattr(params, name)
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise SolverParamsError(f"{name} must be an integer >= {low}, got {value!r}")
    if params.max_angle_step_deg > 180:  # type: ignore[attr-defined]
        raise SolverParamsError(
            f"max_angle_step_deg must be <= 180, got {params.max_angle_step_deg!r}")  # type: ignore[attr-defined]
    for name in _FLAGS:
        if not isinstance(getattr(params, name), (bool, np.bool_)):
            raise SolverParamsError(f"{name} must be True or False, got {getattr(params, name)!r}")


@dataclass(frozen=True)
class GoalParams:
    """Parameters of a goals solve (frozen).

    The defaults (DLS, step 1, epsilon 1e-3, damping 0.03 x reach, 45 degree cap, 500
    iterations) are the chain solver's tuned ones (see `SolverParams`).

    Attributes:
        method: which method (`MethodName` or its value: pinv, dls, sdls, transpose, ccd).
        step: factor on each update (1 = the method's full step).
        epsilon: a position part is reached at this distance, file length units.
        angle_epsilon_deg: an orientation part is reached at this angle, degrees.
        max_iterations: iterations `solve` runs at most.
        max_angle_step_deg: cap on any rotation DOF's change in one iteration, degrees.
        use_limits: respect the skeleton's joint limits (and the problem must have them).
        damping: DLS damping as a fraction of the problem's reach (lambda, length units).
        adaptive_damping: DLS's lambda is at most the weighted error's size, so it fades
            near the goals (a several-goals solve with a posture needs about 40% fewer
            iterations; the chain API keeps the fixed lambda its results were tuned with).
        pinv_tolerance: singular values below this times the largest count as zero.
        stall_window: iterations over which progress is judged.
        stall_progress: a solve is stalled (unreachable) when, over the window, the weighted
            error improved by less than this fraction of what the step allows: a full step
            (1) needs 3% over 5 iterations, step 0.001 needs 3% of the 0.5% it can do.
        restart_on_stall: `solve` tries once from mid-range after a stall (never `Stepper`).
        release_limits: a frame that stalls with DOFs on their limits goes on once with
            those limits released by their multipliers before it is stalled (`Engine.stalled`,
            `Engine._release`): pinning a DOF by the sign of the update alone can stop the
            pose short of a reachable target. Off: the path of the solver before it.
        bend_straight_limbs: a frame that stalls with a (nearly) straight limb short of its
            end goal has the knee bent off its straight limit and goes on (`ikviewer.ik.bend`;
            no restart, no jump). Off: the path of the solver before it.
    """

    method: MethodName = MethodName.DLS  # type: ignore[attr-defined]
    step: float = 1.0
    epsilon: float = 1e-3
    angle_epsilon_deg: float = 0.1
    max_iterations: int = 500
    max_angle_step_deg: float = 45.0
    use_limits: bool = True
    damping: float = 0.03
    pinv_tolerance: float = 1e-3
    stall_window: int = 5
    stall_progress: float = 0.03
    restart_on_stall: bool = True
    adaptive_damping: bool = True
    release_limits: bool = True
    bend_straight_limbs: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "method", _method(self.method))
        _validate(self)

    @property
    def needed_progress(self) -> float:
        """Relative improvement over the stall window below which a solve has stalled."""
        allowed = 1.0 - (1.0 - min(self.step, 1.0)) ** self.stall_window
        return self.stall_progress * allowed


SolverName = MethodName


@dataclass(frozen=True)
class SolverParams:
    """The chain API's parameters: `GoalParams` with ``solver`` for ``method``, the
    default angle epsilon and a fixed DLS damping. See `GoalParams` for every field."""

    # (the defaults are GoalParams' own, so the two cannot drift apart)
    solver: MethodName = GoalParams.method
    step: float = GoalParams.step
    epsilon: float = GoalParams.epsilon
    max_iterations: int = GoalParams.max_iterations
    max_angle_step_deg: float = GoalParams.max_angle_step_deg
    use_limits: bool = GoalParams.use_limits
    damping: float = GoalParams.damping
    pinv_tolerance: float = GoalParams.pinv_tolerance
    stall_window: int = GoalParams.stall_window
    stall_progress: float = GoalParams.stall_progress
    restart_on_stall: bool = GoalParams.restart_on_stall
    adaptive_damping: bool = False  # the chain results stay those of the fixed lambda
    release_limits: bool = GoalParams.release_limits
    bend_straight_limbs: bool = GoalParams.bend_straight_limbs

    def __post_init__(self) -> None:
        object.__setattr__(self, "solver", _method(self.solver))
        _validate(self)

    @property
    def angle_epsilon_deg(self) -> float:
        """The default angle epsilon (the chain API has no orientation goals)."""
        return GoalParams.angle_epsilon_deg

    def goal_params(self) -> GoalParams:
        """The same settings as `GoalParams`."""
        values = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "solver"}
        return GoalParams(method=self.solver, **values)
