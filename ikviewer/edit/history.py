"""Undo/redo history of commands; a continuous drag coalesces into one entry.

Usage (the session does this; a viewer calls the session)::

    history = History()
    edit = history.do(command, edit, merge="drag key 0")   # applies and records
    edit = history.do(next_command, edit, merge="drag key 0")  # same entry (coalesced)
    history.seal()                                          # the drag ended
    edit = history.undo(edit)                               # back to before the drag

Commands pushed with the same non-None `merge` id, with no `seal`, undo or other command in
between, form one entry. An entry can carry a payload (the session keeps the derived clip
rows before and after, so undo and redo restore them bit for bit).
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import Any

from ikviewer.edit.commands import Command
from ikviewer.edit.data import Edit


@dataclass
class Entry:
    """One undo step: its commands in applied order, a merge id and a caller's payload."""

    commands: list[Command]
    merge: Hashable | None = None
    payload: dict[str, Any] = field(default_factory=dict)

    @property
    def label(self) -> str:
        """The first command's label."""
        return self.commands[0].label


class History:
    """An undo and a redo stack of `Entry`.

    Attributes:
        limit: the most entries kept (the oldest are dropped).
    """

    def __init__(self, limit: int = 1000) -> None:
        self.limit = limit
        self._undo: list[Entry] = []
        self._redo: list[Entry] = []
        self._open = False  # may the last entry take more commands with its merge id?

    def do(self, command: Command, edit: Edit, merge: Hashable | None = None) -> Edit:
        """Apply `command` to `edit`, record it (coalesced into the last entry when `merge`
        matches an open entry) and clear the redo stack. Returns the new edit."""
        new_edit = command.apply(edit)
        last = self._undo[-1] if self._undo else None
        if merge is not None and self._open and last is not None and last.merge == merge:
            last.commands.append(command)
        else:
            self._undo.append(Entry([command], merge))
            del self._undo[: -self.limit]
        self._open = merge is not None
        self._redo.clear()
        return new_edit

    def seal(self) -> None:
        """End the current drag: the next command starts a new entry."""
        self._open = False

    @property
    def last(self) -> Entry | None:
        """The entry `undo` would revert."""
        return self._undo[-1] if self._undo else None

    @property
    def next(self) -> Entry | None:
        """The entry `redo` would apply."""
        return self._redo[-1] if self._redo else None

    @property
    def can_undo(self) -> bool:
        """True when there is something to undo."""
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        """True when there is something to redo."""
        return bool(self._redo)

    def undo(self, edit: Edit) -> Edit:
        """Revert the last entry (a no-op when there is none)."""
        if not self._undo:
            return edit
        entry = self._undo.pop()
        for command in reversed(entry.commands):
            edit = command.revert(edit)
        self._redo.append(entry)
        self._open = False
        return edit

    def redo(self, edit: Edit) -> Edit:
        """Apply the last undone entry again (a no-op when there is none)."""
        if not self._redo:
            return edit
        entry = self._redo.pop()
        for command in entry.commands:
            edit = command.apply(edit)
        self._undo.append(entry)
        self._open = False
        return edit

    def clear(self) -> None:
        """Forget everything."""
        self._undo.clear()
        self._redo.clear()
        self._open = False
