"""Tests for ikviewer.edit.commands and .history: apply/revert, undo/redo, drags coalesce."""

from __future__ import annotations

from dataclasses import replace

import pytest

from ikviewer.edit.commands import (
    StaleCommandError,
    add_key,
    add_plant,
    add_plants,
    remove_key,
    replace_key,
    replace_plant,
)
from ikviewer.edit.data import Edit, Key, KeyGoal, Plant
from ikviewer.edit.history import History

KEY = Key(10, 3, 3, (KeyGoal("rhand", position=(1.0, 2.0, 3.0)),))
PLANT = Plant("lfoot", 20, 30)


def test_every_command_reverts_to_the_edit_before() -> None:
    """revert(apply(e)) == e for add, replace and remove of keys and plants."""
    edit = Edit(keys=(KEY,), plants=(PLANT,))
    commands = [add_key(edit, replace(KEY, frame=40)), remove_key(edit, 0),
                replace_key(edit, 0, replace(KEY, before=9)), add_plant(edit, PLANT),
                replace_plant(edit, 0, replace(PLANT, blend=2)),
                add_plants(edit, (PLANT, replace(PLANT, bone="rfoot")))]
    for command in commands:
        after = command.apply(edit)
        assert after != edit
        assert command.revert(after) == edit


def test_a_stale_command_is_refused() -> None:
    """Applying a replace to an edit whose key differs raises instead of changing it."""
    edit = Edit(keys=(KEY,))
    command = replace_key(edit, 0, replace(KEY, frame=12))
    with pytest.raises(StaleCommandError):
        command.apply(Edit(keys=(replace(KEY, frame=11),)))


def test_undo_redo_walk_the_history() -> None:
    """Undo goes back one entry at a time, redo forward; a new command clears redo."""
    history = History()
    e0 = Edit()
    e1 = history.do(add_key(e0, KEY), e0)
    e2 = history.do(add_plant(e1, PLANT), e1)
    assert history.undo(e2) == e1
    assert history.undo(e1) == e0
    assert not history.can_undo and history.undo(e0) == e0
    assert history.redo(e0) == e1
    e3 = history.do(remove_key(e1, 0), e1)
    assert e3 == Edit() and not history.can_redo


def test_a_drag_is_one_entry() -> None:
    """Commands with one merge id coalesce until seal(); one undo reverts the whole drag."""
    history = History()
    edit = history.do(add_key(Edit(), KEY), Edit())
    start = edit
    for x in range(20):
        moved = replace(KEY, goals=(KeyGoal("rhand", position=(1.0 + x, 2.0, 3.0)),))
        edit = history.do(replace_key(edit, 0, moved), edit, merge="drag key 0")
    history.seal()
    edit = history.do(replace_key(edit, 0, replace(edit.keys[0], after=5)), edit,
                      merge="drag key 0")
    assert history.last is not None and len(history.last.commands) == 1
    edit = history.undo(edit)
    assert edit.keys[0].goals[0].position == (20.0, 2.0, 3.0)
    assert history.last is not None and len(history.last.commands) == 20
    assert history.undo(edit) == start


def test_history_limit_drops_the_oldest() -> None:
    """Only `limit` entries are kept."""
    history = History(limit=3)
    edit = Edit()
    for frame in range(5):
        edit = history.do(add_key(edit, replace(KEY, frame=frame)), edit)
    for _ in range(3):
        edit = history.undo(edit)
    assert [k.frame for k in edit.keys] == [0, 1] and not history.can_undo
