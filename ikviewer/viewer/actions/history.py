"""Undo and redo: every change is one step holding the snapshots from before and after it."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TypeVar

from ikviewer.viewer.actions.solve import _set_goals, rest_on_pose
from ikviewer.viewer.history import Snapshot
from ikviewer.viewer.state import AppState

F = TypeVar("F", bound=Callable[..., object])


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
    state.ui.edited_bone = None  # the Curves follow what this change edits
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


def undo_depth(state: AppState) -> int:
    """How many steps Ctrl+Z can undo."""
    return state.session.undo.depth


def undo(state: AppState) -> bool:
    """Ctrl+Z: put back the frame, pose, ball and goals from before the last step (and the
    clip rows of a key or plant change)."""
    return _travel(state, "undo")


def redo(state: AppState) -> bool:
    """Ctrl+Shift+Z or Ctrl+Y: apply the last undone step again."""
    return _travel(state, "redo")


def _travel(state: AppState, direction: str) -> bool:
    """One step back ("undo": to the snapshot before it) or forward ("redo": after it)."""
    if state.session.keying is not None:  # (`viewer.actions.keying`)
        state.ui.info_message = (
            f"{direction}: wait, {state.session.keying.label} is still being solved")
        return False
    step = getattr(state.session.undo, direction)()
    if step is None:
        return False
    if step.clip_op and state.session.clip_edit is not None:
        getattr(state.session.clip_edit, direction)()
    _restore(state, step.before if direction == "undo" else step.after)
    done = {"undo": "undone", "redo": "redone"}[direction]
    state.ui.info_message = f"{done}: {step.label}"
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
    rest_on_pose(state)
