"""The IK after a change: FK, settling, and the one place the solver is rebuilt."""

from __future__ import annotations

import numpy as np

from ikviewer.errors import IKViewerError
from ikviewer.ik import IKSolver, Stepper
from ikviewer.viewer.goals import (
    ViewerGoal,
    ViewerGoalKind,
    build_goal_problem,
    follow_pins,
    goal_params,
)
from ikviewer.viewer.state import AppState


def _refresh_fk(state: AppState) -> None:
    state.session.fk = state.session.document.fk()
    end_bone = state.session.document.chain.end
    state.session.status.end_world = np.array(state.session.fk.end_world[end_bone], dtype=float)
    state.session.status.distance = float(
        np.linalg.norm(state.session.status.end_world - state.session.document.target_world)
    )


def _unsettle(state: AppState, reset_history: bool = True) -> None:
    """Something changed (target, pose, chain, settings): the IK must look again. A solve
    that starts after the last one settled starts a new convergence curve."""
    if state.session.status.settled:
        state.session.convergence.clear()
    state.session.status.settled = False
    if state.session.status.state != "paused":
        state.session.status.state = "moving"
    if reset_history:
        state.session.solver.reset()
        state.session.status.iterations_total = 0


def _rebuild_solver(state: AppState) -> None:
    """The one rebuild after a change of chain or settings: the chain solver and, in goals
    mode, the goals `Stepper`, both from the current settings (a Solver slider moved in
    goals mode must reach the solve that runs)."""
    session = state.session
    session.solver = IKSolver(session.document.chain, session.params)
    if session.goals and session.stepper is not None:
        _set_goals(state, session.goals)  # (a new Stepper with these settings; unsettles)
        return
    _unsettle(state)


def _settle_if_reached(state: AppState) -> None:
    status = state.session.status
    if status.distance <= float(state.session.params.epsilon) and not state.session.paused:
        status.state, status.settled = "converged", True


def _first_reach(goals: tuple[ViewerGoal, ...]) -> int | None:
    return next((i for i, g in enumerate(goals) if g.kind is ViewerGoalKind.REACH), None)


def _set_goals(state: AppState, goals: tuple[ViewerGoal, ...],
               fixed: frozenset[str] | None = None) -> bool:
    """Use `goals` (and `fixed`); False with the error shown when the core refuses them."""
    session = state.session
    fixed = session.fixed if fixed is None else fixed
    if not goals:
        session.goals, session.fixed, session.stepper, session.goal_reports = (), fixed, None, ()
        _rebuild_solver(state)
        return True
    use_limits = bool(session.params.use_limits) and _has_limits(session.document.skeleton)
    goals = follow_pins(goals)  # (Balance: over the pinned feet)
    try:
        problem = build_goal_problem(session.document.skeleton, goals, fixed,
                                     session.posture_weight, use_limits, session.stiffness,
                                     up_axis=session.document.up_axis)
        stepper = Stepper(problem, goal_params(session.params, use_limits))
    except IKViewerError as error:
        state.ui.error_message = str(error)
        return False
    session.goals, session.fixed, session.stepper = goals, fixed, stepper
    session.goal_reports = ()
    state.ui.error_message = ""
    first = _first_reach(goals)
    if first is not None:
        session.document.target_world = goals[first].target_world.copy()
    _unsettle(state)
    return True


def _ensure_stepper(state: AppState) -> None:
    if state.session.goals_mode and state.session.stepper is None:
        _set_goals(state, state.session.goals)


def _has_limits(skeleton: object) -> bool:
    return skeleton.cached("viewer.has_limits",  # type: ignore[attr-defined]
                           lambda: bool(np.isfinite(skeleton.limits()).any()))
