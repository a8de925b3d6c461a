"""What a goals solve returns: per-goal reports, one-pose results, batch results."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import NamedTuple

import numpy as np

from ikviewer.ik.goals import GoalKind


class IKState(str, Enum):
    """Where a solve stands after a call."""

    CONVERGED = "converged"
    MOVING = "moving"
    UNREACHABLE = "unreachable"


class GoalReport(NamedTuple):
    """One goal's outcome (a named tuple: made on every viewer frame, it must be cheap).

    Attributes:
        bone: the goal's bone.
        kind: position, orientation, pose or pin.
        position_error: distance of the tip from its target, file units (None: no position).
        orientation_error_deg: angle from the target rotation, degrees (None: no orientation).
        reached: every part within its epsilon.
    """

    bone: str
    kind: GoalKind
    position_error: float | None
    orientation_error_deg: float | None
    reached: bool


class SolveResult(NamedTuple):
    """The outcome of `solve` or one `Stepper.iterate` call (a named tuple, as GoalReport).

    Attributes:
        values: (n_dofs,) the new pose (radians, file units); the input is never mutated.
        state: converged (every goal reached; posture settled), moving, or unreachable.
        iterations: iterations done in this call (a rejected, shortened step counts).
        seconds: wall time of the call.
        errors: (iterations,) weighted total error after each iteration (never increasing,
            but at an accepted restart).
        goals: one report per goal, in the problem's order.
        engine: which engine iterated: "compiled" or "numpy".
    """

    values: np.ndarray
    state: IKState
    iterations: int
    seconds: float
    errors: np.ndarray
    goals: tuple[GoalReport, ...]
    engine: str = "numpy"

    @property
    def reached(self) -> bool:
        """True when every goal is reached."""
        return all(g.reached for g in self.goals)


@dataclass(frozen=True)
class BatchResult:
    """The outcome of `solve_batch` over F frames.

    Attributes:
        values: (F, n_dofs) the solved poses.
        reached: (F,) every active goal reached.
        states: (F,) `IKState` values as strings.
        iterations: (F,) iterations per frame.
        position_error: (F, m) per goal, file units; nan where a goal has no position part.
        orientation_error_deg: (F, m) per goal, degrees; nan where it has no orientation.
        seconds: wall time of the call.
        engine: which engine iterated: "compiled" or "numpy".
    """

    values: np.ndarray
    reached: np.ndarray
    states: np.ndarray
    iterations: np.ndarray
    position_error: np.ndarray
    orientation_error_deg: np.ndarray
    seconds: float
    engine: str = "numpy"
