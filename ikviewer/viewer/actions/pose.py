"""The pose and the target: typed and dragged targets, handles moved, reset, a pose put back."""

from __future__ import annotations

import numpy as np

from ikviewer.viewer.actions.history import _track_edit, _undoable
from ikviewer.viewer.actions.solve import _ensure_stepper, _first_reach, _refresh_fk, _unsettle
from ikviewer.viewer.goals import ViewerGoalKind
from ikviewer.viewer.state import AppState


@_undoable("target", merge=True)
def type_target(state: AppState, target_world: np.ndarray) -> None:
    """The Target fields: move the ball (typed or dragged values: one undo step)."""
    set_target(state, target_world)


def set_target(state: AppState, target_world: np.ndarray) -> None:
    """Move the target ball (world, file units): the chain's, or in goals mode the first
    reach goal's (the ball the Target fields show; none without a reach goal). Non-finite
    values are ignored."""
    target = np.asarray(target_world, dtype=float).reshape(3)
    if not np.all(np.isfinite(target)):
        return
    session = state.session
    if session.goals_mode:
        first = _first_reach(session.goals)
        if first is not None:
            _move_goal(state, first, target)
        return
    if np.array_equal(target, session.document.target_world):
        return
    session.document.target_world = target.copy()
    if session.stepper is not None:
        session.stepper.retarget(0, target_world=target)  # (the chain's reach goal)
    _unsettle(state)
    session.status.distance = float(np.linalg.norm(session.status.end_world - target))


def move_handle(state: AppState, handle: int, centre_world: np.ndarray) -> None:
    """Move handle number `handle` (in `handles(state)`) to `centre_world` (world, file units)."""
    session = state.session
    if not session.goals_mode:
        if handle == 0:
            set_target(state, centre_world)
            _track_edit(state)
        return
    if _move_goal(state, handle, centre_world):
        _track_edit(state)


def _move_goal(state: AppState, handle: int, centre_world: np.ndarray) -> bool:
    """Goals mode: move goal `handle`'s target (a reach, pose, pole or aim ball) to
    `centre_world`; False when nothing moved (another kind, the same point, not finite)."""
    session = state.session
    point = np.asarray(centre_world, dtype=float).reshape(3)
    if not 0 <= handle < len(session.goals) or not np.all(np.isfinite(point)):
        return False
    goal = session.goals[handle]
    if goal.kind not in (ViewerGoalKind.REACH, ViewerGoalKind.POSE, ViewerGoalKind.POLE,
                         ViewerGoalKind.AIM) or np.array_equal(
            point, goal.target_world):
        return False
    _ensure_stepper(state)
    goals = list(session.goals)
    goals[handle] = goal.moved(point)
    session.goals = tuple(goals)
    if session.stepper is not None:
        session.stepper.retarget(handle, target_world=point)
    if handle == _first_reach(session.goals):
        session.document.target_world = point.copy()
        session.status.distance = float(np.linalg.norm(session.status.end_world - point))
    _unsettle(state, reset_history=False)
    return True


@_undoable("reset pose")
def reset_pose(state: AppState) -> None:
    """R: back to the loaded frame (or the rest pose), the ball on the end effector.

    Were the ball left where it was, the running IK would pull the chain straight back to
    it within a frame and the reset would not be seen.
    """
    state.session.document.reset_pose()
    _unsettle(state)
    _refresh_fk(state)
    ball_to_effector(state)


def ball_to_effector(state: AppState) -> None:
    """Put the target ball exactly on the end effector (the chain is then converged; in goals
    mode the first reach goal's ball on its bone's tip)."""
    set_target(state, state.session.status.end_world)


def set_pose_values(state: AppState, values: np.ndarray) -> None:
    """Replace the whole pose (e.g. Esc restoring the pose from before a drag)."""
    state.session.document.values = np.array(values, dtype=float)
    state.session.document.store()
    _unsettle(state)
    _refresh_fk(state)
