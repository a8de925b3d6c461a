"""Goals (context menu, Goals section): add, pin, fix, weigh, turn, delete, report."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from ikviewer.ik.stiffness import ROOT_STIFFNESS_RANGE, STIFFNESS_RANGE
from ikviewer.viewer.actions.history import _undoable
from ikviewer.viewer.actions.solve import (
    _ensure_stepper,
    _first_reach,
    _set_goals,
    _unsettle,
    has_reach_goal,
)
from ikviewer.viewer.goals import ViewerGoal, ViewerGoalKind, goal_at
from ikviewer.viewer.state import AppState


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
        if goal.kind.is_point:  # (pole, aim, balance: the solver's own measure)
            target = tuple(float(v) for v in goal.target_world)
            out.append(GoalReport(goal.bone or None, goal.kind.trace_kind, target,
                                  None if core is None else core.position_error,
                                  None if core is None else core.orientation_error_deg,
                                  bool(core is not None and core.reached)))
            continue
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


def _anchor_goals(state: AppState) -> None:
    """Another frame is shown: every goal moves onto its bone there (the frame shows its own
    pose; dragging a handle then edits this frame)."""
    session = state.session
    session.goals = tuple(
        dataclasses.replace(goal_at(goal.kind, session.document.skeleton, session.fk,
                                    goal.bone, masses=session.masses), weight=goal.weight)
        for goal in session.goals)
    first = _first_reach(session.goals)
    if first is not None:  # (the Target fields show the first reach goal's ball)
        session.document.target_world = session.goals[first].target_world.copy()
    # The solver is rebuilt when something moves again (not on every frame of a playback).
    session.stepper = None
    session.goal_reports = ()
    session.status.distance = 0.0 if has_reach_goal(state) else float("nan")


@_undoable("add goal")
def add_goal(state: AppState, kind: ViewerGoalKind | str, bone: str) -> bool:
    """Context menu: reach with / orient / pin / pole target / aim at `bone` (a pin replaces a
    goal on that bone), or Balance (the bone ignored)."""
    kind = ViewerGoalKind(kind)
    session = state.session
    goals = session.goals or _chain_goals(state)
    new = goal_at(kind, session.document.skeleton, session.fk, bone, masses=session.masses)
    if kind is ViewerGoalKind.BALANCE:
        goals = tuple(g for g in goals if g.kind is not ViewerGoalKind.BALANCE)
        return _set_goals(state, (*goals, new))
    same_bone = [i for i, g in enumerate(goals) if g.bone == bone]
    if kind.is_pin or any(goals[i].kind is kind for i in same_bone):
        goals = tuple(g for g in goals if g.bone != bone or (not kind.is_pin and g.kind != kind))
    fixed = session.fixed - {bone}
    return _set_goals(state, (*goals, new), fixed)


def apply_goal_spec(state: AppState, spec: object) -> bool:
    """Use one `solve --goals` problem (--goals): its goals, fixed bones, root mode, masses
    (Balance's mass model) and posture: its weight, its reference (towards the rest pose,
    or the pose each solve starts from, the viewer's own way) and stiffness (of the bones it
    lists; the others keep the viewer's defaults), as `solve --goals` uses them."""
    from ikviewer.viewer.goals import goals_from_spec

    session = state.session
    before = (session.masses, session.posture_weight, session.root_mode, session.stiffness,
              session.posture_reference)
    session.masses = {str(k): float(v) for k, v in (getattr(spec, "masses", None) or {}).items()}
    session.root_mode = str(getattr(getattr(spec, "root", None), "value", "auto"))
    goals = goals_from_spec(spec, session.document.skeleton, session.fk)
    posture = getattr(spec, "posture", None)
    session.posture_weight = float(posture.weight) if posture is not None else 0.0
    session.posture_reference = (str(getattr(posture.reference, "value", posture.reference))
                                 if posture is not None else "start")
    if posture is not None and posture.stiffness:
        session.stiffness = {**session.stiffness,
                             **{str(k): float(v) for k, v in dict(posture.stiffness).items()}}
    if _set_goals(state, goals, frozenset(getattr(spec, "fixed", ()))):
        return True
    (session.masses, session.posture_weight, session.root_mode, session.stiffness,
     session.posture_reference) = before  # (refused: the error is shown)
    return False


@_undoable("balance")
def set_balance(state: AppState, on: bool) -> bool:
    """Background menu: Balance on (a centre-of-mass goal over the pinned feet) or off."""
    goals = state.session.goals
    has = any(g.kind is ViewerGoalKind.BALANCE for g in goals)
    if on == has:
        return True
    if on:
        return add_goal.__wrapped__(state, ViewerGoalKind.BALANCE, "")
    rest = tuple(g for g in goals if g.kind is not ViewerGoalKind.BALANCE)
    return _set_goals(state, rest if any(not g.kind.is_pin for g in rest) else ())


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
    if not any(not g.kind.is_pin for g in rest):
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
    """A bone's posture stiffness (0.1..10; the root's 1..1000; goals mode)."""
    root = state.session.document.skeleton.bones[0].name
    low, high = ROOT_STIFFNESS_RANGE if bone == root else STIFFNESS_RANGE
    state.session.stiffness[bone] = float(np.clip(stiffness, low, high))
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
