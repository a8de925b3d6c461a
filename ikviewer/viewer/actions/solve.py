"""The IK after a change: FK, settling, and the one place the solver (the session's one
`Stepper`) is rebuilt."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ikviewer.errors import IKViewerError
from ikviewer.ik import GoalParams, Stepper, chain_problem
from ikviewer.viewer.goals import ViewerGoal, ViewerGoalKind, build_goal_problem, follow_pins
from ikviewer.viewer.state import AppState

if TYPE_CHECKING:
    from ikviewer.edit.derive import DeriveParams


def effector_bone(state: AppState) -> int:
    """The bone whose tip the Target, the Status distance and the trace's ``end`` describe:
    the chain's end bone, or in goals mode the first reach goal's bone (the chain's end
    without one)."""
    session = state.session
    first = _first_reach(session.goals) if session.goals_mode else None
    if first is None:
        return int(session.document.chain.end)
    return session.document.skeleton.index(session.goals[first].bone)


def has_reach_goal(state: AppState) -> bool:
    """True when there is a ball the Status distance measures: the chain's, or in goals mode
    a reach goal's. Goals mode with none (pins, orientations, aims only) has no ball drawn,
    so no distance either (NaN; the Status says so)."""
    session = state.session
    return not session.goals_mode or _first_reach(session.goals) is not None


def _refresh_fk(state: AppState) -> None:
    state.session.fk = state.session.document.fk()
    end_bone = effector_bone(state)
    state.session.status.end_world = np.array(state.session.fk.end_world[end_bone], dtype=float)
    state.session.status.distance = float(
        np.linalg.norm(state.session.status.end_world - state.session.document.target_world)
    ) if has_reach_goal(state) else float("nan")


def _unsettle(state: AppState, reset_history: bool = True) -> None:
    """Something changed (target, pose, chain, settings): the IK must look again. A solve
    that starts after the last one settled starts a new convergence curve."""
    if state.session.status.settled:
        state.session.convergence.clear()
    state.session.status.settled = False
    if state.session.status.state != "paused":
        state.session.status.state = "moving"
    if reset_history:
        if state.session.stepper is not None:
            state.session.stepper.reset()
        state.session.status.iterations_total = 0


def _rebuild(state: AppState) -> bool:
    """The one rebuild after a change of chain, goals or settings: the session's one
    `Stepper`, on its goals (goals mode) or on the chain's goals (the simple mode: a reach
    goal on the end bone, the chain's DOFs free; `chain_problem`), with `session.params` as
    they are, so every setting reaches the solve that runs (and the clip edit's derive of
    the keys and plants made from now on: `clip_derive_params`). False, with the error shown, when
    the core refuses the goals (the Stepper before stays)."""
    session = state.session
    document = session.document
    if session.clip_edit is not None:  # the keys and plants solved from now on, likewise
        session.clip_edit.params = clip_derive_params(session.params)
    try:
        if session.goals:
            problem = build_goal_problem(document.skeleton, session.goals, session.fixed,
                                         session.posture_weight, session.params.use_limits,
                                         session.stiffness, up_axis=document.up_axis,
                                         masses=session.masses, root=session.root_mode,
                                         posture_reference=session.posture_reference)
        else:
            problem = chain_problem(document.chain, document.target_world,
                                    session.params.use_limits)
        stepper = Stepper(problem, session.params)
    except IKViewerError as error:
        state.ui.error_message = str(error)
        return False
    session.stepper, session.goal_reports = stepper, ()
    state.ui.error_message = ""
    first = _first_reach(session.goals)
    if first is not None:
        document.target_world = session.goals[first].target_world.copy()
    if not has_reach_goal(state):  # (the last reach goal deleted: no ball, no distance)
        session.status.distance = float("nan")
    _unsettle(state)
    return True


def clip_derive_params(params: GoalParams) -> DeriveParams:
    """The clip editor's settings for the viewer's keys and plants: the Solver section's
    (`session.params`) as they are (the derive never restarts a frame whatever they say)."""
    from ikviewer.edit.derive import DeriveParams  # noqa: PLC0415 (the clip editor: on demand)

    return DeriveParams(ik=params)


def _settle_if_reached(state: AppState) -> None:
    status = state.session.status
    if status.distance <= float(state.session.params.epsilon) and not state.session.paused:
        status.state, status.settled = "converged", True


def rest_on_pose(state: AppState) -> None:
    """The IK rests on the pose shown (a key's solve swapped in, an undone step): the Status
    describes the goals as they are at that pose, with no iteration. Converged when every
    goal is reached there (the chain: its tip within epsilon of the ball), else unreachable;
    the distance is the chain's tip's (or the first reach goal's) from its target."""
    session = state.session
    status = session.status
    _refresh_fk(state)
    session.goal_reports = ()
    if session.goals_mode:
        _ensure_stepper(state)
    if session.stepper is not None:
        session.stepper.reset()
    reached = status.distance <= float(session.params.epsilon)
    if session.goals_mode and session.stepper is not None:
        result = session.stepper.iterate(session.document.values, 0)  # (reports, no step)
        session.goal_reports = result.goals
        first = _first_reach(session.goals)
        if first is not None and result.goals[first].position_error is not None:
            status.distance = float(result.goals[first].position_error)
        reached = all(report.reached for report in result.goals)
    status.state = "converged" if reached else "unreachable"
    status.settled = True


def _first_reach(goals: tuple[ViewerGoal, ...]) -> int | None:
    return next((i for i, g in enumerate(goals) if g.kind is ViewerGoalKind.REACH), None)


def _set_goals(state: AppState, goals: tuple[ViewerGoal, ...],
               fixed: frozenset[str] | None = None) -> bool:
    """Use `goals` (and `fixed`; no goals: the chain); False with the error shown when the
    core refuses them (the goals before stay)."""
    session = state.session
    before = session.goals, session.fixed
    session.goals = follow_pins(goals)  # (Balance: over the pinned feet)
    session.fixed = session.fixed if fixed is None else fixed
    if _rebuild(state):
        return True
    session.goals, session.fixed = before
    return False


def _ensure_stepper(state: AppState) -> None:
    """The Stepper, rebuilt when something dropped it (another frame shown in goals mode)."""
    if state.session.stepper is None:
        _rebuild(state)
