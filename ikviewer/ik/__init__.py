"""Inverse kinematics on goals (numpy only): goals, problems, methods, the driver, chains.

Goals API: ``problem = build_problem(skeleton, [PositionGoal("rhand", p), PinGoal("lfoot",
"pose")], posture=Posture(0.1))``; ``solve(problem, values)``; ``Stepper(problem).iterate(values,
5)`` a few iterations per frame; ``solve_batch(problem, frames)`` for F frames at once.
Chain API: ``IKSolver(build_chain(skeleton, "rclavicle", "rhand")).solve(values, target)``.
Settings: one type, `GoalParams` (``GoalParams(method="ccd", epsilon=0.01)``), for both.
Engine: ``use_engine("auto"|"compiled"|"numpy")`` (auto by default: the compiled kernels when
they are in numba's cache; see `ikviewer.ik.compiled.choice`).
Modules: `goals` (one file per kind), `problem`, `params`, `methods` (one file per method),
`driver`, `results`, `reduced` (the reduced kinematic model), `limits`, `chain`, `solver`.
"""

from ikviewer.ik.chain import Chain, build_chain
from ikviewer.ik.compiled.choice import EngineChoice, use_engine
from ikviewer.ik.driver import Stepper, solve, solve_batch, solve_batch_in_rings
from ikviewer.ik.goals import (
    AimGoal,
    ComGoal,
    GoalKind,
    OrientationGoal,
    PinGoal,
    PinMode,
    PoleGoal,
    PoseGoal,
    PositionGoal,
    Posture,
    PostureReference,
)
from ikviewer.ik.limits import LimitViolation, clamp_into_limits, limit_violations
from ikviewer.ik.methods import METHODS, MethodInfo, MethodName, make_method
from ikviewer.ik.params import GoalParams, SolverParamsError
from ikviewer.ik.problem import Problem, RootMode, build_problem
from ikviewer.ik.results import BatchResult, GoalReport, IKState, SolveResult
from ikviewer.ik.solver import IKResult, IKSolver, chain_problem

__all__ = [
    "METHODS", "AimGoal", "BatchResult", "Chain", "ComGoal", "EngineChoice", "GoalKind",
    "GoalParams", "GoalReport", "IKResult", "IKSolver", "IKState", "LimitViolation", "MethodInfo",
    "MethodName", "OrientationGoal", "PinGoal", "PinMode", "PoleGoal", "PoseGoal", "PositionGoal",
    "Posture", "PostureReference", "Problem", "RootMode", "SolveResult", "SolverParamsError",
    "Stepper", "build_chain", "build_problem", "chain_problem",
    "clamp_into_limits", "limit_violations", "make_method", "solve", "solve_batch",
    "solve_batch_in_rings", "use_engine",
]
