"""Every change the panels, keys and mouse make to `AppState` goes through these functions."""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple, TypeVar

import numpy as np

from ikviewer.edit.clock import PlaybackClock
from ikviewer.errors import IKViewerError
from ikviewer.ik import IKSolver, IKState, SolverName, SolverParams, Stepper
from ikviewer.model import Motion
from ikviewer.resources import resource_dir
from ikviewer.viewer.document import Document
from ikviewer.viewer.goals import (
    ViewerGoal,
    ViewerGoalKind,
    build_goal_problem,
    goal_at,
    goal_params,
)
from ikviewer.viewer.handles import Handle, HandleKind
from ikviewer.viewer.history import Snapshot
from ikviewer.viewer.layout import panel_layout
from ikviewer.viewer.session import EditSession
from ikviewer.viewer.state import AppState
from ikviewer.viewer.view import ViewState

if TYPE_CHECKING:
    from ikviewer.viewer.camera import OrbitCamera
    from ikviewer.viewer.scene import DisplayOptions


MAX_CONVERGENCE_POINTS = 5000
F = TypeVar("F", bound=Callable[..., object])


# ---- undo / redo -------------------------------------------------------------------------
def snapshot(state: AppState) -> Snapshot:
    """The edit as it stands (frame, pose, ball, goals, fixed bones)."""
    session = state.session
    document = session.document
    return Snapshot(document.row, document.values.copy(), document.target_world.copy(),
                    session.goals, session.fixed)


def begin_edit(state: AppState, label: str, merge: bool = False) -> None:
    """The user starts a change: it and the solve that follows are one undo step. With
    `merge`, a change with the same label as the open step joins it (a slider's drag)."""
    history = state.session.undo
    if merge and history.open and history.last_label == label:
        return
    history.seal()
    history.begin(label, snapshot(state))


def _undoable(label: str, merge: bool = False) -> Callable[[F], F]:
    """Make an action one undo step (opened before it runs, closed by the next change)."""

    def wrap(action: F) -> F:
        @functools.wraps(action)
        def run(state: AppState, *args: object, **kwargs: object) -> object:
            begin_edit(state, label, merge)
            result = action(state, *args, **kwargs)
            _track_edit(state)
            return result

        return run  # type: ignore[return-value]

    return wrap


def _track_edit(state: AppState) -> None:
    """After a change or an IK frame: the open step ends here."""
    state.session.undo.update(snapshot(state))


# ---- building ----------------------------------------------------------------------------
def create_state(
    document: Document,
    params: SolverParams,
    camera: OrbitCamera,
    display: DisplayOptions,
    iterations_per_frame: int | None = None,
) -> AppState:
    """A fresh `AppState` on `document` with a solver for its chain, FK done, camera framed."""
    session = EditSession(document=document, params=params,
                          solver=IKSolver(document.chain, params), clock=_clock(document))
    state = AppState(session=session, view=ViewState(camera=camera, display=display))
    if iterations_per_frame is not None:
        set_iterations_per_frame(state, iterations_per_frame)
    state.ui.file_ui.save_path = default_save_path(document)
    _refresh_fk(state)
    if state.session.status.distance <= float(params.epsilon):
        state.session.status.state, state.session.status.settled = "converged", True
    open_clip_edit(state)
    frame_scene(state)
    return state


def _clock(document: Document) -> PlaybackClock:
    clip = document.clip
    clock = PlaybackClock(clip.n_frames, clip.frame_time_s)
    clock.seek(document.row)
    return clock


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
    state.session.solver = IKSolver(state.session.document.chain, state.session.params)
    _unsettle(state)


# ---- IK settings -------------------------------------------------------------------------
def chain_names(state: AppState) -> tuple[str, str]:
    """(start bone name, end bone name) of the current chain."""
    chain = state.session.document.chain
    bones = chain.skeleton.bones
    return bones[chain.start].name, bones[chain.end].name


def set_end_bone(state: AppState, name: str) -> bool:
    """Make `name` the end bone (the start stays). False, with the error shown, if impossible.

    The ball moves onto the new end bone's tip: the new chain starts converged instead of
    lunging at a target that was placed for another bone.
    """
    if not _set_chain(state, chain_names(state)[0], name):
        return False
    ball_to_effector(state)
    return True


def set_start_bone(state: AppState, name: str) -> bool:
    """Make `name` the start bone (the end stays). False, with the error shown, if impossible.

    The target stays: a longer chain may reach what a shorter one could not.
    """
    return _set_chain(state, name, chain_names(state)[1])


def _set_chain(state: AppState, start: str, end: str) -> bool:
    try:
        state.session.document.set_chain(start, end)
    except IKViewerError as error:
        state.ui.error_message = str(error)
        return False
    state.ui.error_message = ""
    _rebuild_solver(state)
    _refresh_fk(state)
    return True


def set_params(state: AppState, **changes: object) -> bool:
    """Change solver settings (`SolverParams` field names); False (error shown) when invalid."""
    try:
        params = dataclasses.replace(state.session.params, **changes)
    except (ValueError, TypeError, IKViewerError) as error:
        state.ui.error_message = f"invalid IK setting: {error}"
        return False
    switched_on = bool(params.use_limits) and not bool(state.session.params.use_limits)
    state.session.params = params
    state.ui.error_message = ""
    if switched_on:
        _move_into_limits(state)
    _rebuild_solver(state)
    return True


def _move_into_limits(state: AppState) -> None:
    """Limits switched (back) on: the moving DOFs go into their ranges, then the IK goes on
    from there (a pose dragged through the chest with limits off must not stay there)."""
    from ikviewer.ik import clamp_into_limits

    document = state.session.document
    inside = clamp_into_limits(document.loaded.skeleton, document.values)
    if not np.array_equal(inside, document.values):
        moved = int(np.count_nonzero(inside != document.values))
        document.values = inside
        _refresh_fk(state)
        state.ui.info_message = f"joint limits on: {moved} DOF(s) moved into their ranges"


def limits_warning(document: Document) -> str:
    """A plain warning naming each DOF of the opened pose outside its file's limits, or ''."""
    from ikviewer.ik import limit_violations

    skeleton = document.loaded.skeleton
    if skeleton.source_format != "asf":
        return ""
    found = limit_violations(skeleton, document.values, tolerance_rad=1e-6)
    if not found:
        return ""
    shown = "; ".join(v.message() for v in found[:3])
    more = f" (and {len(found) - 3} more)" if len(found) > 3 else ""
    return f"this pose breaks its file's joint limits: {shown}{more}"


def set_solver(state: AppState, name: str) -> bool:
    """Choose the IK method by name ("pinv", "dls", "sdls", "transpose", "ccd")."""
    try:
        solver = SolverName(name)
    except ValueError:
        state.ui.error_message = f"unknown solver {name!r}"
        return False
    return set_params(state, solver=solver)


def set_iterations_per_frame(state: AppState, count: int) -> None:
    """IK iterations per frame, clamped to 1..500."""
    state.session.iterations_per_frame = int(np.clip(int(count), 1, 500))


def set_paused(state: AppState, paused: bool) -> None:
    """Pause or resume the IK."""
    state.session.paused = bool(paused)
    if state.session.paused:
        state.session.status.state = "paused"
    else:
        _unsettle(state, reset_history=False)


def toggle_pause(state: AppState) -> None:
    """Space: pause/resume the IK."""
    set_paused(state, not state.session.paused)


# ---- pose and target ---------------------------------------------------------------------
@_undoable("target", merge=True)
def type_target(state: AppState, target_world: np.ndarray) -> None:
    """The Target fields: move the ball (typed or dragged values: one undo step)."""
    set_target(state, target_world)


def set_target(state: AppState, target_world: np.ndarray) -> None:
    """Move the target ball (world, file units); non-finite values are ignored."""
    target = np.asarray(target_world, dtype=float).reshape(3)
    if not np.all(np.isfinite(target)):
        return
    if np.array_equal(target, state.session.document.target_world):
        return
    state.session.document.target_world = target.copy()
    _unsettle(state)
    state.session.status.distance = float(np.linalg.norm(state.session.status.end_world - target))


def move_handle(state: AppState, handle: int, centre_world: np.ndarray) -> None:
    """Move handle number `handle` (in `handles(state)`) to `centre_world` (world, file units)."""
    session = state.session
    if not session.goals_mode:
        if handle == 0:
            set_target(state, centre_world)
            _track_edit(state)
        return
    point = np.asarray(centre_world, dtype=float).reshape(3)
    if not 0 <= handle < len(session.goals) or not np.all(np.isfinite(point)):
        return
    goal = session.goals[handle]
    if goal.kind not in (ViewerGoalKind.REACH, ViewerGoalKind.POSE) or np.array_equal(
            point, goal.target_world):
        return
    _ensure_stepper(state)
    goals = list(session.goals)
    goals[handle] = goal.moved(point)
    session.goals = tuple(goals)
    if session.stepper is not None:
        session.stepper.retarget(handle, target_world=point)
    if handle == _first_reach(session.goals):
        session.document.target_world = point.copy()
    _unsettle(state, reset_history=False)
    _track_edit(state)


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
    """Put the target ball exactly on the end effector (the chain is then converged)."""
    set_target(state, state.session.status.end_world)


def set_pose_values(state: AppState, values: np.ndarray) -> None:
    """Replace the whole pose (e.g. Esc restoring the pose from before a drag)."""
    state.session.document.values = np.array(values, dtype=float)
    state.session.document.store()
    _unsettle(state)
    _refresh_fk(state)


def frame_scene(state: AppState) -> None:
    """F: frame the skeleton and the ball in the part of the window the panels leave free."""
    fk = state.session.fk
    points = np.vstack([fk.start_world, fk.end_world,
                        *(h.centre_world[None, :] for h in handles(state))])
    width, height = state.view.viewport_px
    left, right = free_region_px(state)
    free_width = max(right - left, 1.0)
    state.view.camera.frame_points(points, aspect=free_width / max(height, 1))
    # Centre the framed skeleton in the free region, not in the whole window.
    state.view.camera.pan((left + right) / 2.0 - width / 2.0, 0.0, state.view.viewport_px)
    state.view.camera_moved_by_user = False


def free_region_px(state: AppState) -> tuple[float, float]:
    """(left, right) window x range not covered by the side panels."""
    width = float(state.view.viewport_px[0])
    layout = panel_layout(state.view.viewport_px, state.view.ui_scale)
    left = 0.0 if state.ui.left_panel_collapsed else layout.left_px
    right = width - (0.0 if state.ui.right_panel_collapsed else layout.right_px)
    if right - left < width * 0.3:  # a tiny window: use it all
        return 0.0, width
    return left, right


def panel_width_px(state: AppState, left: bool) -> float:
    """Width of the left or right panel column in window pixels (`layout.panel_layout`)."""
    layout = panel_layout(state.view.viewport_px, state.view.ui_scale)
    return layout.left_px if left else layout.right_px


def reset_camera(state: AppState) -> None:
    """The camera's default orientation, framing the skeleton."""
    state.view.camera.reset()
    frame_scene(state)


class GoalReport(NamedTuple):
    """A goal as the panels and the trace show it (None where the kind has none)."""

    bone: str
    kind: str
    target: tuple[float, float, float] | None
    position_error: float | None
    orientation_error_deg: float | None
    reached: bool


def goal_reports(state: AppState) -> list[GoalReport]:
    """The session's goals: the chain's position goal on the end bone, and for a chain
    through a common ancestor the pin holding the start bone."""
    session = state.session
    if session.goals_mode:
        return _goal_mode_reports(state)
    chain = session.document.chain
    bones = session.document.skeleton.bones
    target = tuple(float(v) for v in session.document.target_world)
    distance = float(session.status.distance)
    reports = [GoalReport(bones[chain.end].name, "position", target, distance, None,
                          distance <= float(session.params.epsilon))]
    if getattr(chain, "through_ancestor", False):
        anchor = tuple(float(v) for v in session.fk.start_world[chain.start])
        reports.append(GoalReport(bones[chain.start].name, "pin", anchor, 0.0, None, True))
    return reports


def _goal_mode_reports(state: AppState) -> list[GoalReport]:
    session = state.session
    reports = session.goal_reports
    fk = session.fk
    skeleton = session.document.skeleton
    out = []
    for i, goal in enumerate(session.goals):
        core = reports[i] if i < len(reports) else None
        if goal.target_world is not None:
            target = tuple(float(v) for v in goal.target_world)
            error = float(np.linalg.norm(fk.end_world[skeleton.index(goal.bone)]
                                         - goal.target_world))
        else:
            target, error = None, None
        angle = None
        if goal.rotation_world is not None:
            angle = (core.orientation_error_deg if core is not None
                     and core.orientation_error_deg is not None else 0.0)
        reached = core.reached if core is not None else bool(
            error is None or error <= float(session.params.epsilon))
        out.append(GoalReport(goal.bone, goal.kind.trace_kind, target, error, angle, reached))
    return out


def undo_depth(state: AppState) -> int:
    """How many steps Ctrl+Z can undo."""
    return state.session.undo.depth


def undo(state: AppState) -> bool:
    """Ctrl+Z: put back the frame, pose, ball and goals from before the last step (and the
    clip rows of a key or plant change)."""
    step = state.session.undo.undo()
    if step is None:
        return False
    if step.clip_op and state.session.clip_edit is not None:
        state.session.clip_edit.undo()
    _restore(state, step.before)
    state.ui.info_message = f"undone: {step.label}"
    return True


def redo(state: AppState) -> bool:
    """Ctrl+Shift+Z or Ctrl+Y: apply the last undone step again."""
    step = state.session.undo.redo()
    if step is None:
        return False
    if step.clip_op and state.session.clip_edit is not None:
        state.session.clip_edit.redo()
    _restore(state, step.after)
    state.ui.info_message = f"redone: {step.label}"
    return True


def _restore(state: AppState, shot: Snapshot) -> None:
    session = state.session
    document = session.document
    if shot.row != document.row and document.loaded.motion is not None:
        session.clock.seek(shot.row)
        document.go_to_row(shot.row)
    document.values = shot.values.copy()
    document.store()
    document.target_world = shot.target.copy()
    _set_goals(state, shot.goals, shot.fixed)
    _refresh_fk(state)
    if session.stepper is not None:
        session.stepper.reset()
    reached = session.status.distance <= float(session.params.epsilon)
    session.status.state = "converged" if reached else "unreachable"
    session.status.settled = True


def handles(state: AppState) -> list[Handle]:
    """The session's handles, in goal order: today the target ball of the chain."""
    from ikviewer.viewer.scene import target_handle

    session = state.session
    skeleton = session.document.loaded.skeleton
    if not session.goals_mode:
        return [target_handle(skeleton, session.document.target_world, session.target_state,
                              state.view.display, goal=0)]
    radius = target_handle(skeleton, np.zeros(3), "moving", state.view.display).radius
    reports = _goal_mode_reports(state)
    out = []
    for i, goal in enumerate(session.goals):
        reached = reports[i].reached
        colour = "paused" if session.paused else ("converged" if reached else (
            "unreachable" if session.status.state == "unreachable" else "moving"))
        if goal.kind is ViewerGoalKind.ORIENT:
            tip = session.fk.end_world[skeleton.index(goal.bone)]
            out.append(Handle(HandleKind.GIZMO, np.array(tip, dtype=float), radius * 0.8, colour,
                              i, draggable=False))
        elif goal.kind.is_pin:
            out.append(Handle(HandleKind.PIN, goal.target_world, radius * 0.7, colour, i,
                              draggable=False))
        else:
            out.append(Handle(HandleKind.BALL, goal.target_world, radius, colour, i))
    return out


def update_scene(state: AppState) -> None:
    """Build this frame's scene arrays from the pose, chain, handles and hover state."""
    from ikviewer.viewer.scene import build_scene

    document = state.session.document
    state.view.scene = build_scene(
        document.loaded.skeleton,
        state.session.fk,
        document.chain,
        handles(state),
        hovered=state.ui.hover,
        options=state.view.display,
        floor_y=document.floor_y,
    )


# ---- the per-frame IK --------------------------------------------------------------------
def run_ik_frame(state: AppState) -> None:
    """Run this frame's IK iterations (warm start from the current pose) and refresh FK.

    Does nothing while paused, or once the solver has settled (converged/unreachable) on the
    current target, so a settled chain neither costs time nor jitters. A target already
    within epsilon is converged without an iteration: a file opens showing exactly its own
    pose (the ball sits on the effector) and only moving something starts the IK.
    """
    status = state.session.status
    status.frame_iterations = 0
    status.frame_ms = 0.0
    if state.session.paused:
        status.state = "paused"
        return
    if status.settled:
        return
    session = state.session
    if not session.goals_mode and status.distance <= float(session.params.epsilon):
        status.state, status.settled = "converged", True
        return
    if session.goals_mode:
        _run_goals_frame(state)
        return
    started = time.perf_counter()
    result = session.solver.iterate(
        session.document.values, session.document.target_world, session.iterations_per_frame
    )
    status.frame_ms = (time.perf_counter() - started) * 1000.0
    state.session.document.values = result.values
    state.session.document.store()
    if result.iterations and len(session.convergence) < MAX_CONVERGENCE_POINTS:
        session.convergence.extend(float(d) for d in result.distances)
    if result.iterations:
        _track_edit(state)
    status.frame_iterations = int(result.iterations)
    status.iterations_total += int(result.iterations)
    status.state = IKState(result.state).value
    status.settled = result.state is not IKState.MOVING
    _refresh_fk(state)


def _run_goals_frame(state: AppState) -> None:
    session, status = state.session, state.session.status
    _ensure_stepper(state)
    if session.stepper is None:
        return
    started = time.perf_counter()
    result = session.stepper.iterate(session.document.values, session.iterations_per_frame)
    status.frame_ms = (time.perf_counter() - started) * 1000.0
    session.document.values = np.array(result.values, dtype=float)
    session.document.store()
    session.goal_reports = result.goals
    status.frame_iterations = int(result.iterations)
    status.iterations_total += int(result.iterations)
    status.state = IKState(result.state).value
    status.settled = result.state is not IKState.MOVING
    _refresh_fk(state)
    first = _first_reach(session.goals)
    if first is not None and result.goals[first].position_error is not None:
        status.distance = float(result.goals[first].position_error)
    if result.iterations and len(session.convergence) < MAX_CONVERGENCE_POINTS:
        session.convergence.extend(float(e) for e in result.errors)
    if result.iterations:
        _track_edit(state)


def _first_reach(goals: tuple[ViewerGoal, ...]) -> int | None:
    return next((i for i, g in enumerate(goals) if g.kind is ViewerGoalKind.REACH), None)


# ---- goals (the context menu) ------------------------------------------------------------
def _chain_goals(state: AppState) -> tuple[ViewerGoal, ...]:
    """The simple mode's chain as goals: reach with the end bone, pin the start bone's pose
    for a chain through a common ancestor."""
    document = state.session.document
    chain = document.chain
    bones = document.skeleton.bones
    goals = [ViewerGoal(ViewerGoalKind.REACH, bones[chain.end].name,
                        document.target_world.copy())]
    if chain.through_ancestor:
        goals.append(goal_at(ViewerGoalKind.PIN_POSE, document.skeleton, state.session.fk,
                             bones[chain.start].name))
    return tuple(goals)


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
    try:
        problem = build_goal_problem(session.document.skeleton, goals, fixed,
                                     session.posture_weight, use_limits, session.stiffness)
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


def _anchor_goals(state: AppState) -> None:
    """Another frame is shown: every goal moves onto its bone there (the frame shows its own
    pose; dragging a handle then edits this frame)."""
    session = state.session
    session.goals = tuple(
        dataclasses.replace(goal_at(goal.kind, session.document.skeleton, session.fk,
                                    goal.bone), weight=goal.weight)
        for goal in session.goals)
    # The solver is rebuilt when something moves again (not on every frame of a playback).
    session.stepper = None
    session.goal_reports = ()
    session.status.distance = 0.0


def _ensure_stepper(state: AppState) -> None:
    if state.session.goals_mode and state.session.stepper is None:
        _set_goals(state, state.session.goals)


def _has_limits(skeleton: object) -> bool:
    return skeleton.cached("viewer.has_limits",  # type: ignore[attr-defined]
                           lambda: bool(np.isfinite(skeleton.limits()).any()))


@_undoable("add goal")
def add_goal(state: AppState, kind: ViewerGoalKind | str, bone: str) -> bool:
    """Context menu: reach with / orient / pin `bone` (a pin replaces a goal on that bone)."""
    kind = ViewerGoalKind(kind)
    session = state.session
    goals = session.goals or _chain_goals(state)
    new = goal_at(kind, session.document.skeleton, session.fk, bone)
    same_bone = [i for i, g in enumerate(goals) if g.bone == bone]
    if kind.is_pin or any(goals[i].kind is kind for i in same_bone):
        goals = tuple(g for g in goals if g.bone != bone or (not kind.is_pin and g.kind != kind))
    fixed = session.fixed - {bone}
    return _set_goals(state, (*goals, new), fixed)


def apply_goal_spec(state: AppState, spec: object) -> bool:
    """Use the goals, posture and fixed bones of one `solve --goals` problem (--goals)."""
    from ikviewer.viewer.goals import goals_from_spec

    session = state.session
    goals = goals_from_spec(spec, session.document.skeleton, session.fk)
    posture = getattr(spec, "posture", None)
    session.posture_weight = float(posture.weight) if posture is not None else 0.0
    return _set_goals(state, goals, frozenset(getattr(spec, "fixed", ())))


@_undoable("unpin")
def unpin(state: AppState, bone: str) -> bool:
    """Context menu: drop the pins of `bone`."""
    goals = tuple(g for g in state.session.goals if not (g.bone == bone and g.kind.is_pin))
    return _set_goals(state, goals)


@_undoable("delete goal")
def delete_goal(state: AppState, index: int) -> bool:
    """Delete goal `index` (from its handle's menu or the Goals list); none left: the simple
    chain mode again."""
    goals = state.session.goals
    if not 0 <= index < len(goals):
        return False
    rest = goals[:index] + goals[index + 1:]
    if not any(g.kind in (ViewerGoalKind.REACH, ViewerGoalKind.ORIENT) for g in rest):
        rest = ()  # pins alone have nothing to do
    end = state.session.document.skeleton.bones[state.session.document.chain.end].name
    if (len(rest) == 1 and rest[0].kind is ViewerGoalKind.REACH and rest[0].bone == end
            and not state.session.fixed and not state.session.document.chain.through_ancestor):
        state.session.document.target_world = rest[0].target_world.copy()
        rest = ()  # just the chain's ball again: the simple mode
    return _set_goals(state, rest)


@_undoable("clear goals")
def clear_goals(state: AppState) -> bool:
    """Back to the simple mode (the chain and its ball)."""
    return _set_goals(state, (), frozenset())


@_undoable("fix")
def set_fixed(state: AppState, bone: str, fixed: bool) -> bool:
    """Context menu: fix (its DOFs never move) or unfix `bone`."""
    session = state.session
    new = session.fixed | {bone} if fixed else session.fixed - {bone}
    goals = session.goals or _chain_goals(state)
    return _set_goals(state, goals, frozenset(new))


@_undoable("goal weight", merge=True)
def set_goal_weight(state: AppState, index: int, weight: float) -> bool:
    """A goal's weight (> 0; clamped to 0.01..100)."""
    goals = list(state.session.goals)
    if not 0 <= index < len(goals):
        return False
    goals[index] = dataclasses.replace(goals[index], weight=float(np.clip(weight, 0.01, 100.0)))
    return _set_goals(state, tuple(goals))


@_undoable("posture weight", merge=True)
def set_posture_weight(state: AppState, weight: float) -> bool:
    """The posture term's weight in goals mode (0..1; 0 switches it off)."""
    state.session.posture_weight = float(np.clip(weight, 0.0, 1.0))
    return _set_goals(state, state.session.goals) if state.session.goals else True


@_undoable("stiffness", merge=True)
def set_stiffness(state: AppState, bone: str, stiffness: float) -> bool:
    """A bone's posture stiffness (0.1..10; goals mode)."""
    state.session.stiffness[bone] = float(np.clip(stiffness, 0.1, 10.0))
    return _set_goals(state, state.session.goals) if state.session.goals else True


@_undoable("rotate goal", merge=True)
def set_goal_rotation(state: AppState, index: int, rotation_world: np.ndarray) -> bool:
    """Turn an orientation (or pose pin) goal's target rotation (world)."""
    goals = list(state.session.goals)
    if not 0 <= index < len(goals) or goals[index].rotation_world is None:
        return False
    goals[index] = goals[index].turned(rotation_world)
    state.session.goals = tuple(goals)
    _ensure_stepper(state)
    if state.session.stepper is not None:
        state.session.stepper.retarget(index, rotation_world=goals[index].rotation_world)
    _unsettle(state, reset_history=False)
    return True


def record_history(state: AppState) -> None:
    """Append this frame's distance to the plot's history."""
    state.session.history.append(state.view.time_s, state.session.status.distance)


# ---- files -------------------------------------------------------------------------------
def default_save_path(document: Document) -> str:
    """Where "Save" proposes to write: ``<stem>_edited.amc|bvh`` beside the opened file.

    The built-in skeleton lives inside the installed package, which is no place for a user's
    work, so its edits are proposed in the current folder instead.
    """
    loaded = document.loaded
    extension = ".bvh" if loaded.skeleton.source_format == "bvh" else ".amc"
    source = Path(loaded.motion_path or loaded.path)
    name = source.stem + "_edited" + extension
    if source.resolve().parent == resource_dir("assets").resolve():
        return str(Path.cwd() / name)
    return str(source.with_name(name))


def browser_start(state: AppState, current: str | Path | None) -> Path:
    """Where the file chooser opens: the folder a file was last chosen in, else beside
    `current` (the open file), except for the built-in skeleton, which lives inside the
    installed package: then the current folder."""
    last = state.ui.file_ui.last_folder
    if last and Path(last).is_dir():
        return Path(last)
    if current is None:
        return Path.cwd()
    current = Path(current)
    if current.resolve().parent == resource_dir("assets").resolve():
        return Path.cwd()
    return current


def check_save_path(path: str | Path, extension: str) -> str:
    """'' when `path` is a usable file name ending in `extension` (".amc" / ".bvh", any case),
    else the reason, e.g. "x.amcfr : the name must end in .amc (no spaces around it)"."""
    text = str(path)
    name = Path(text).name
    if not text.strip() or not name:
        return "type a file name to save to"
    if text != text.strip():
        return f"{text!r}: the name has spaces around it"
    if Path(text).suffix.lower() != extension or name.lower() == extension:
        return f"{text}: the name must end in {extension}"
    return ""


def _replace_document(state: AppState, document: Document) -> None:
    state.session.document = document
    state.session.clip_edit = None
    state.session.undo.clear()
    state.session.goals, state.session.fixed, state.session.stepper = (), frozenset(), None
    state.session.stiffness = {}
    state.session.saved_values = None
    state.session.clock = _clock(document)
    state.ui.error_message = ""
    state.session.history.clear()
    state.ui.file_ui.save_path = default_save_path(document)
    state.ui.file_ui.confirm_overwrite = False
    state.ui.hover = None
    state.ui.hover_cache = None
    state.ui.drag = None
    _rebuild_solver(state)
    _refresh_fk(state)
    open_clip_edit(state)
    frame_scene(state)


def open_file(state: AppState, path: str | Path, motion: str | Path | None = None,
              bvh_positions: str = "auto") -> bool:
    """Open a skeleton (ASF, optionally with an AMC, or BVH) in place of the current one;
    `bvh_positions` ("add", "replace", "auto") for a BVH's position channels.

    On failure the current skeleton stays and the error ("path:line: message") is shown.
    """
    try:
        document = Document.open(path, motion=motion, bvh_positions=bvh_positions)
    except IKViewerError as error:
        state.ui.error_message = str(error)
        return False
    except OSError as error:  # a reader that let one through: never crash the viewer
        state.ui.error_message = f"{path}: {error}"
        return False
    _replace_document(state, document)
    also = f" + {Path(motion).name}" if motion else ""
    state.ui.info_message = f"opened {Path(path).name}{also}"
    warning = limits_warning(document)
    if warning:
        state.ui.info_message += f"; {warning}"
    return True


def apply_motion(state: AppState, motion_path: str | Path) -> bool:
    """Apply an AMC to the current ASF skeleton, keeping the chain (first frame shown)."""
    loaded = state.session.document.loaded
    if loaded.skeleton.source_format != "asf":
        state.ui.error_message = f"{motion_path}: an AMC motion needs an ASF skeleton open first"
        return False
    start, end = chain_names(state)
    try:
        document = Document.open(loaded.path, motion=motion_path, start=start, end=end)
    except IKViewerError as error:
        state.ui.error_message = str(error)
        return False
    except OSError as error:
        state.ui.error_message = f"{motion_path}: {error}"
        return False
    # The new document's ball is beside the hand of the motion's first frame: the old one
    # was placed for another pose (often far away: CMU motions start anywhere in the room).
    _replace_document(state, document)
    state.ui.info_message = f"applied motion {Path(motion_path).name}"
    return True


def open_dropped(state: AppState, paths: list[str]) -> None:
    """Files dropped on the window: skeletons open, an .amc applies to the open ASF.

    An ASF and an AMC dropped together open as one; extra files are ignored.
    """
    by_kind: dict[str, str] = {}
    for raw in paths:
        suffix = Path(raw).suffix.lower()
        kind = {".asf": "skeleton", ".bvh": "skeleton", ".amc": "motion"}.get(suffix)
        if kind is None:
            state.ui.error_message = f"{raw}: not an .asf, .amc or .bvh file"
            continue
        by_kind.setdefault(kind, raw)
    if "skeleton" in by_kind:
        motion = by_kind.get("motion") if by_kind["skeleton"].lower().endswith(".asf") else None
        open_file(state, by_kind["skeleton"], motion)
    elif "motion" in by_kind:
        apply_motion(state, by_kind["motion"])


def motion_frame_numbers(state: AppState) -> np.ndarray:
    """The frame numbers the frame slider can pick ((0,) when there is no motion)."""
    motion = state.session.document.loaded.motion
    if motion is None:
        return np.zeros(0, dtype=int)
    if state.session.document.loaded.skeleton.source_format == "bvh":
        return np.arange(1, motion.n_frames + 1)
    return np.asarray(motion.frame_numbers, dtype=int)


def set_motion_frame(state: AppState, frame_number: int) -> bool:
    """Show motion frame `frame_number` (the file's number: AMC number, BVH row from 1).

    The pose shown before is kept in the clip (edits are never lost by choosing another
    frame); the new frame shows its edited values with the ball on its end effector, and the
    camera moves with the root, so a subject walking across the room stays in view.
    """
    clip = state.session.document.clip
    if state.session.document.loaded.motion is None or not clip.has_frame(frame_number):
        state.ui.error_message = f"frame {frame_number} does not exist"
        return False
    state.ui.error_message = ""
    row = clip.index(frame_number)
    state.session.clock.seek(row)
    show_row(state, row)
    return True


def show_row(state: AppState, row: int) -> None:
    """Show clip row `row` (see `set_motion_frame`); nothing happens for the current row."""
    document = state.session.document
    if row == document.row and document.frame is not None:
        return
    root_before = state.session.fk.start_world[0].copy()
    document.go_to_row(row)
    _unsettle(state)
    _refresh_fk(state)
    ball_to_effector(state)
    if state.session.goals_mode:
        _anchor_goals(state)
    _settle_if_reached(state)
    state.view.camera.translate(state.session.fk.start_world[0] - root_before)


def _settle_if_reached(state: AppState) -> None:
    status = state.session.status
    if status.distance <= float(state.session.params.epsilon) and not state.session.paused:
        status.state, status.settled = "converged", True


# ---- playback ----------------------------------------------------------------------------
def has_timeline(state: AppState) -> bool:
    """True when the motion has more than one frame (then the timeline shows)."""
    document = state.session.document
    return document.loaded.motion is not None and document.clip.n_frames > 1


def toggle_playback(state: AppState) -> None:
    """Space: play or pause the motion (nothing for a single frame)."""
    if has_timeline(state):
        state.session.clock.toggle()


def set_playing(state: AppState, playing: bool) -> None:
    """Play (True) or pause the motion."""
    if not has_timeline(state):
        return
    if playing:
        state.session.clock.play()
    else:
        state.session.clock.pause()


def step_frames(state: AppState, frames: int) -> None:
    """Left/Right: pause and go `frames` rows on (negative: back), wrapping when looping."""
    if not has_timeline(state):
        return
    state.session.clock.step(int(frames))
    show_row(state, state.session.clock.frame_index)


def go_to_end(state: AppState, last: bool) -> None:
    """Shift+Left/Right: pause on the first (False) or the last (True) frame."""
    if not has_timeline(state):
        return
    clock = state.session.clock
    clock.pause()
    clock.seek(clock.n_frames - 1 if last else 0)
    show_row(state, clock.frame_index)


def set_loop(state: AppState, loop: bool) -> None:
    """Loop the playback at the ends (else stop at the last frame)."""
    state.session.clock.loop = bool(loop)


def set_speed(state: AppState, speed: float) -> None:
    """Playback rate (1 = the file's frame rate), clamped to 0.05..4."""
    state.session.clock.speed = float(np.clip(float(speed), 0.05, 4.0))


def update_playback(state: AppState) -> None:
    """Once per loop frame: while playing, show the clock's row (edits applied live)."""
    clock = state.session.clock
    if has_timeline(state) and clock.playing:
        show_row(state, clock.frame_index)


def _save_destination(state: AppState, path: str | Path, overwrite: bool,
                      clip: bool) -> tuple[Path, tuple[Path, ...]] | None:
    """The checks `save_pose` and `save_clip` share: the name's extension, never an opened
    file, and an existing file only when confirmed (else the panel is asked to confirm).

    Returns:
        (target path, opened files to protect), or None (error or confirmation shown).
    """
    loaded = state.session.document.loaded
    extension = ".bvh" if loaded.skeleton.source_format == "bvh" else ".amc"
    problem = check_save_path(path, extension)
    if problem:
        state.ui.error_message = problem
        return None
    target = Path(path).expanduser()
    protect = tuple(p for p in (loaded.path, loaded.motion_path) if p is not None)
    if any(Path(p).resolve() == target.resolve() for p in protect):
        state.ui.error_message = f"{target}: refusing to overwrite the opened file"
        return None
    if target.exists() and not overwrite:
        state.ui.file_ui.confirm_overwrite = True
        state.ui.file_ui.confirm_clip = clip
        return None
    state.ui.file_ui.confirm_overwrite = False
    return target, protect


def save_pose(state: AppState, path: str | Path, overwrite: bool = False) -> bool:
    """Save the edited pose: AMC for ASF skeletons, BVH for BVH skeletons (one frame).

    Never overwrites the opened files. An existing file is only replaced with
    `overwrite=True`; otherwise `file_ui.confirm_overwrite` is set for the panel to ask.
    """
    document = state.session.document
    loaded = document.loaded
    checked = _save_destination(state, path, overwrite, clip=False)
    if checked is None:
        return False
    target, protect = checked
    skeleton = loaded.skeleton
    frame_number = document.frame if document.frame is not None else 1
    frame_time = loaded.motion.frame_time_s if loaded.motion is not None else 1.0 / 120.0
    motion = Motion(skeleton, document.values[None, :].copy(), np.array([frame_number]),
                    frame_time)
    try:
        if skeleton.source_format == "bvh":
            from ikviewer.formats.bvh import write_bvh

            write_bvh(target, motion, protect=protect)
        else:
            from ikviewer.formats.amc import write_amc

            write_amc(target, motion, protect=protect)
    except IKViewerError as error:
        state.ui.error_message = str(error)
        return False
    except OSError as error:
        state.ui.error_message = f"{target}: {error.strerror or error}"
        return False
    state.ui.error_message = ""
    state.ui.info_message = f"saved {target}"
    return True


def save_clip(state: AppState, path: str | Path, overwrite: bool = False) -> bool:
    """Save the whole edited clip (every frame; AMC with the opened header and frame numbers,
    or BVH), with the same checks and confirmation as `save_pose`. Clears "unsaved"."""
    document = state.session.document
    checked = _save_destination(state, path, overwrite, clip=True)
    if checked is None:
        return False
    target, protect = checked
    document.store()
    try:
        document.clip.save(target, protect=protect)
    except IKViewerError as error:
        state.ui.error_message = str(error)
        return False
    state.session.saved_values = document.clip.values.copy()
    state.ui.error_message = ""
    state.ui.info_message = f"saved {document.clip.n_frames} frames to {target}"
    return True


def unsaved(state: AppState) -> bool:
    """True when the clip differs from what was opened or last saved."""
    clip = state.session.document.clip
    saved = state.session.saved_values
    reference = clip.original if saved is None or saved.shape != clip.values.shape else saved
    return bool(np.any(clip.values != reference))


# ---- unsaved changes -----------------------------------------------------------------------
def guarded(state: AppState, action: Callable[..., object], *args: object) -> None:
    """Run `action(state, *args)` (open another file, quit) now, or, with unsaved changes,
    after the user answers the "unsaved changes" prompt."""
    if unsaved(state):
        state.ui.pending = (action, args)
    else:
        action(state, *args)


def request_quit(state: AppState) -> None:
    """Ctrl+Q or the window's close button: quit, asking first about unsaved changes."""
    guarded(state, _quit)


def _quit(state: AppState) -> None:
    state.ui.quit_requested = True


def answer_pending(state: AppState, answer: str) -> None:
    """The prompt's answer: "save" (the clip, then go on), "discard" (go on) or "cancel"."""
    pending = state.ui.pending
    state.ui.pending = None
    if pending is None or answer == "cancel":
        return
    if answer == "save" and not save_clip(state, state.ui.file_ui.save_path, overwrite=True):
        return  # the error shows; nothing is lost
    action, args = pending
    action(state, *args)


def reopen_bvh(state: AppState, positions: str) -> bool:
    """Open the current BVH again with the other position convention ("add" / "replace")."""
    loaded = state.session.document.loaded
    if loaded.skeleton.source_format != "bvh":
        return False
    return open_file(state, loaded.path, bvh_positions=positions)


# ---- keys and plants (the clip edit: `ikviewer.edit.session`) ----------------------------
def tick_recovery(state: AppState) -> None:
    """Once per frame: let the clip edit write a pending change to its recovery file when it
    is due (at most every few seconds), so a crash loses at most that much."""
    if state.session.clip_edit is not None:
        state.session.clip_edit.tick()


def open_clip_edit(state: AppState, edit: object | None = None) -> bool:
    """Start the clip edit (keys, plants, recovery) of a motion with several frames; with
    `edit` (an `Edit`, e.g. from --edits) derived at once. False, error shown, if it does not
    fit the clip."""
    from ikviewer.edit.data import Edit
    from ikviewer.edit.session import EditSession as ClipEditSession

    session = state.session
    document = session.document
    session.clip_edit = None
    if not has_timeline(state):
        return edit is None
    document.store()
    try:
        session.clip_edit = ClipEditSession(document.clip, edit or Edit())
    except IKViewerError as error:
        state.ui.error_message = str(error)
        session.clip_edit = ClipEditSession(document.clip)
        return False
    _reload_row(state)
    return True


def _reload_row(state: AppState) -> None:
    """The current row's values changed in the clip (derived): show them."""
    document = state.session.document
    document.values = document.clip.values[document.row].copy()
    _refresh_fk(state)
    ball_to_effector(state)
    _settle_if_reached(state)


def _clip_do(state: AppState, command: object, label: str,
             before: Snapshot | None = None) -> bool:
    """Apply a key/plant command to the clip edit as one undo step (undo puts back
    `before`, default: the state as it is now)."""
    session = state.session
    if session.clip_edit is None:
        return False
    session.document.store()
    session.undo.seal()
    session.undo.begin(label, snapshot(state) if before is None else before, clip_op=True)
    try:
        session.clip_edit.do(command)
    except IKViewerError as error:
        session.undo.take_open()  # the refused change leaves no step (nor a redo)
        state.ui.error_message = str(error)
        return False
    _reload_row(state)
    _track_edit(state)
    session.undo.seal()
    state.ui.error_message = ""
    return True


FOOT_NAMES = ("lfoot", "rfoot", "leftfoot", "rightfoot", "footl", "footr", "ltoes", "rtoes",
              "lefttoebase", "righttoebase")


def foot_bones(state: AppState) -> list[str]:
    """The feet of the skeleton (CMU lfoot/rfoot, BVH LeftFoot/RightFoot, any prefix)."""
    from ikviewer.viewer.document import _normalise

    skeleton = state.session.document.skeleton
    found: dict[str, str] = {}
    for bone in skeleton.bones:
        norm = _normalise(bone.name)
        if norm in FOOT_NAMES:
            found.setdefault(norm, bone.name)
    for pair in (("lfoot", "rfoot"), ("leftfoot", "rightfoot"), ("footl", "footr"),
                 ("ltoes", "rtoes"), ("lefttoebase", "righttoebase")):
        if all(name in found for name in pair):
            return [found[name] for name in pair]
    return list(found.values())[:2]


def detect_foot_plants(state: AppState) -> bool:
    """Plants section: find the feet's plants in the original clip and add them (one step)."""
    from ikviewer.edit.commands import add_plants
    from ikviewer.edit.plants import detect_plants

    session = state.session
    feet = foot_bones(state)
    if session.clip_edit is None or not feet:
        state.ui.error_message = "no feet found to plant" if not feet else "no clip to plant"
        return False
    plants = detect_plants(session.document.clip, feet)
    if not plants:
        state.ui.info_message = "no plants found"
        return False
    return _clip_do(state, add_plants(session.clip_edit.edit, plants), "detect plants")


def add_plant_here(state: AppState, bone: str, half_frames: int = 10) -> bool:
    """Plants section: plant `bone` over the current frame +- `half_frames` (clipped)."""
    from ikviewer.edit.commands import add_plant
    from ikviewer.edit.data import Plant

    session = state.session
    if session.clip_edit is None:
        return False
    numbers = session.document.clip.frame_numbers
    row = session.document.row
    first = int(numbers[max(0, row - half_frames)])
    last = int(numbers[min(len(numbers) - 1, row + half_frames)])
    return _clip_do(state, add_plant(session.clip_edit.edit, Plant(bone, first, last)),
                    f"plant {bone}")


def remove_plant(state: AppState, index: int) -> bool:
    """Plants section: delete plant `index`."""
    from ikviewer.edit.commands import remove_plant as remove

    clip_edit = state.session.clip_edit
    if clip_edit is None or not 0 <= index < len(clip_edit.edit.plants):
        return False
    return _clip_do(state, remove(clip_edit.edit, index), f"remove plant {index}")


def remove_key(state: AppState, index: int) -> bool:
    """Delete key `index` of the clip edit."""
    from ikviewer.edit.commands import remove_key as remove

    clip_edit = state.session.clip_edit
    if clip_edit is None or not 0 <= index < len(clip_edit.edit.keys):
        return False
    return _clip_do(state, remove(clip_edit.edit, index), f"remove key {index}")


KEY_WINDOW_FRAMES = 30  # a key made by a drag fades in and out over this many frames


def key_index_at(state: AppState, frame_number: int) -> int | None:
    """The index of the clip edit's key at `frame_number` (None: no key there)."""
    clip_edit = state.session.clip_edit
    if clip_edit is None:
        return None
    return next((i for i, k in enumerate(clip_edit.edit.keys) if k.frame == frame_number), None)


def _key_of_goals(state: AppState, before: int, after: int) -> object:
    """A clip key at the current frame holding the current goals (the chain's in simple
    mode, where the bones off the chain are held fixed, as the chain solver holds them)."""
    from ikviewer.edit.data import Key, Posture
    from ikviewer.viewer.goals import key_goals

    session = state.session
    document = session.document
    frame = int(document.clip.frame_numbers[document.row])
    if session.goals_mode:
        goals, fixed = session.goals, tuple(sorted(session.fixed))
    else:
        goals = _chain_goals(state)
        skeleton, chain = document.skeleton, document.chain
        on_chain = {int(b) for b in chain.dof_bones}
        ends = (chain.end, chain.start) if chain.through_ancestor else (chain.end,)
        off = {b for end in ends for b in skeleton.ancestors(end)[:-1]  # not the root
               if b not in on_chain and skeleton.dof_start[b + 1] > skeleton.dof_start[b]}
        fixed = tuple(sorted(skeleton.bones[b].name for b in off))
    posture = None
    if session.goals_mode and session.posture_weight > 0:
        posture = Posture(float(session.posture_weight), "start",
                          tuple(sorted((k, float(v)) for k, v in session.stiffness.items())))
    return Key(frame, before, after, key_goals(goals), posture, fixed)


def key_this_frame(state: AppState) -> bool:
    """A finished IK drag at a frame of a clip: the clip edit gets a key at that frame holding
    the current goals (or its key there is updated, keeping its window), one undo step.

    A new key fades in and out over `KEY_WINDOW_FRAMES` frames, cut to the rows the clip has
    on each side (the first and last rows are then the window's untouched ends). The drag's
    own step is replaced by the key's: undo restores the clip, the pose and the goals from
    before the drag. The frame then shows the clip core's solve of the key (the edited clip,
    as playback shows it) and the viewer's IK rests. False (the drag stays a plain edit of
    the frame) without a clip edit, when nothing moved, or when the key does not fit the edit
    (the reason shown).
    """
    from ikviewer.edit.commands import add_key, replace_key
    from ikviewer.edit.resolve import resolve

    session = state.session
    clip_edit, document = session.clip_edit, session.document
    if clip_edit is None:
        return False
    document.store()
    history = session.undo
    history.update(snapshot(state))
    drag_step = history.take_open()
    if drag_step is None:
        return False
    if drag_step.before.row != document.row or drag_step.before.same_as(drag_step.after):
        history.begin(drag_step.label, drag_step.before)  # put it back as it was
        history.update(drag_step.after)
        return False
    row, last = document.row, document.clip.n_frames - 1
    index = key_index_at(state, int(document.clip.frame_numbers[row]))
    if index is None:
        key = _key_of_goals(state, min(KEY_WINDOW_FRAMES, row),
                            min(KEY_WINDOW_FRAMES, last - row))
        key = _clear_of_others(key, row, clip_edit.edit, document.clip)
        command, label = add_key(clip_edit.edit, key), f"key frame {key.frame}"
    else:
        old = clip_edit.edit.keys[index]
        key = _key_of_goals(state, old.before, old.after)
        command, label = replace_key(clip_edit.edit, index, key), f"change key {index}"
    try:
        resolve(command.apply(clip_edit.edit), document.clip)
    except IKViewerError as error:
        history.begin(drag_step.label, drag_step.before)
        history.update(drag_step.after)
        state.ui.error_message = f"not keyed: {error}"
        return False
    # The row goes back to its values from before the drag, so the key's undo restores them.
    document.values = drag_step.before.values.copy()
    document.store()
    done = _clip_do(state, command, label, before=drag_step.before)
    if done:
        _rest_on_key(state)
    return done


def set_key_window(state: AppState, index: int, before: int, after: int) -> bool:
    """Timeline: key `index` fades in over `before` and out over `after` rows (cut at the
    clip's ends), one undo step; False (the reason shown) when it would overlap another key
    or plant acting on the same bones."""
    from ikviewer.edit.commands import replace_key

    clip_edit = state.session.clip_edit
    if clip_edit is None or not 0 <= index < len(clip_edit.edit.keys):
        return False
    key = clip_edit.edit.keys[index]
    clip = state.session.document.clip
    row = clip.index(key.frame)
    before = int(np.clip(before, 0, row))
    after = int(np.clip(after, 0, clip.n_frames - 1 - row))
    if (before, after) == (key.before, key.after):
        return False
    new = dataclasses.replace(key, before=before, after=after)
    return _clip_do(state, replace_key(clip_edit.edit, index, new), f"window of key {index}")


def _clear_of_others(key: object, row: int, edit: object, clip: object) -> object:
    """`key` with its window shortened so that it stops before the windows of the keys and
    plants acting on the same bones (the clip core refuses two goals on one bone in a row).
    A key whose own row is inside such a window is returned unchanged (resolve refuses it,
    naming the other key or plant)."""
    from ikviewer.edit.resolve import resolve

    mine_goals = {g.bone for g in key.goals}  # type: ignore[attr-defined]
    mine_fixed = set(key.fixed)  # type: ignore[attr-defined]
    resolved = resolve(edit, clip)  # type: ignore[arg-type]
    others = [(
        {g.bone for g in k.goals}, set(k.fixed), a.rows)
        for k, a in zip(resolved.edit.keys, resolved.keys, strict=True)]
    others += [({p.bone}, set(), a.rows)
               for p, a in zip(resolved.edit.plants, resolved.plants, strict=True)]
    before, after = key.before, key.after  # type: ignore[attr-defined]
    for goals, fixed, rows in others:
        if not rows.size or not (mine_goals & (goals | fixed) or mine_fixed & goals):
            continue
        if rows[0] <= row <= rows[-1]:
            return key
        if rows[-1] < row:  # my rows row-before+1..row must start after it
            before = min(before, row - int(rows[-1]))
        else:  # my rows row..row+after-1 must end before it
            after = min(after, int(rows[0]) - row)
    return dataclasses.replace(key, before=before, after=after)  # type: ignore[type-var]


def _rest_on_key(state: AppState) -> None:
    """After a key: the frame shows the derived values, the goals keep their targets, and the
    viewer's IK settles with the state the clip core's solve reached."""
    session = state.session
    clip_edit = session.clip_edit
    frame = int(session.document.clip.frame_numbers[session.document.row])
    reports = [] if clip_edit is None or clip_edit.report is None else [
        r for r in clip_edit.report.keys if r.frame == frame]
    reached = all(g.reached for r in reports for g in r.goals)
    session.goal_reports = ()
    if session.stepper is not None:
        session.stepper.reset()
    session.status.state = "converged" if reached else "unreachable"
    session.status.settled = True


def answer_recovery(state: AppState, restore: bool) -> None:
    """The recovery prompt: restore the unsaved edit found for these files, or discard it."""
    clip_edit = state.session.clip_edit
    if clip_edit is None or clip_edit.recovered is None:
        return
    if restore:
        from ikviewer.edit.session import replace_all

        _clip_do(state, replace_all(clip_edit.edit, clip_edit.recovered), "recover")
        clip_edit.recovered = None
    else:
        clip_edit.recovered = None
        if clip_edit.recovery is not None:
            clip_edit.recovery.discard()
