"""Commands: every change of an `Edit` as a small object with `apply` and `revert`.

A command maps an edit to the next edit (edits are frozen, so nothing is changed in place):
``edit2 = command.apply(edit1)`` and ``command.revert(edit2) == edit1``. Two kinds cover
every change: `SetKey` and `SetPlant` (``old`` None: insert, ``new`` None: remove, both:
replace); `Group` bundles several into one undo entry (e.g. the plants found by detection).
The helpers below build the usual ones::

    add_key(edit, key)            remove_key(edit, i)        replace_key(edit, i, new_key)
    add_plant(edit, plant)        remove_plant(edit, i)      replace_plant(edit, i, new)

`apply` refuses a command that does not fit the edit (the item at the index is not ``old``),
so a stale command never silently changes the wrong key.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from ikviewer.edit.data import Edit, Key, Plant


class Command(Protocol):
    """What the history keeps: a reversible change of an edit."""

    @property
    def label(self) -> str:
        """A short description for menus ("move key 0")."""
        ...

    def apply(self, edit: Edit) -> Edit:
        """The edit after the change."""
        ...

    def revert(self, edit: Edit) -> Edit:
        """The edit before the change (`edit` is what `apply` returned)."""
        ...


class StaleCommandError(ValueError):
    """A command applied to an edit it was not made for."""


def _check(current: tuple, index: int, expected: object | None, what: str) -> None:
    if expected is None:
        if not 0 <= index <= len(current):
            raise StaleCommandError(f"cannot insert {what} {index}: the edit has {len(current)}")
    elif index >= len(current) or current[index] != expected:
        raise StaleCommandError(f"{what} {index} is not the one this command changes")


@dataclass(frozen=True)
class SetKey:
    """Insert (``old`` None), remove (``new`` None) or replace key `index`."""

    index: int
    old: Key | None
    new: Key | None
    label: str = "change key"

    def apply(self, edit: Edit) -> Edit:
        _check(edit.keys, self.index, self.old, "key")
        if self.old is None:
            return Edit(edit.keys[: self.index] + (self.new,) + edit.keys[self.index :],
                        edit.plants)
        return edit.with_key(self.index, self.new)

    def revert(self, edit: Edit) -> Edit:
        return SetKey(self.index, self.new, self.old, self.label).apply(edit)


@dataclass(frozen=True)
class SetPlant:
    """Insert (``old`` None), remove (``new`` None) or replace plant `index`."""

    index: int
    old: Plant | None
    new: Plant | None
    label: str = "change plant"

    def apply(self, edit: Edit) -> Edit:
        _check(edit.plants, self.index, self.old, "plant")
        if self.old is None:
            return Edit(edit.keys,
                        edit.plants[: self.index] + (self.new,) + edit.plants[self.index :])
        return edit.with_plant(self.index, self.new)

    def revert(self, edit: Edit) -> Edit:
        return SetPlant(self.index, self.new, self.old, self.label).apply(edit)


@dataclass(frozen=True)
class Group:
    """Several commands applied in order as one (reverted in reverse order)."""

    commands: tuple[Command, ...]
    label: str = "change"

    def apply(self, edit: Edit) -> Edit:
        for command in self.commands:
            edit = command.apply(edit)
        return edit

    def revert(self, edit: Edit) -> Edit:
        for command in reversed(self.commands):
            edit = command.revert(edit)
        return edit


def add_key(edit: Edit, key: Key) -> SetKey:
    """Append `key`."""
    return SetKey(len(edit.keys), None, key, f"add key at frame {key.frame}")


def remove_key(edit: Edit, index: int) -> SetKey:
    """Remove key `index`."""
    return SetKey(index, edit.keys[index], None, f"remove key {index}")


def replace_key(edit: Edit, index: int, key: Key) -> SetKey:
    """Replace key `index` (move it, change a goal or its window)."""
    return SetKey(index, edit.keys[index], key, f"change key {index}")


def add_plant(edit: Edit, plant: Plant) -> SetPlant:
    """Append `plant`."""
    return SetPlant(len(edit.plants), None, plant, f"add plant on {plant.bone}")


def remove_plant(edit: Edit, index: int) -> SetPlant:
    """Remove plant `index`."""
    return SetPlant(index, edit.plants[index], None, f"remove plant {index}")


def replace_plant(edit: Edit, index: int, plant: Plant) -> SetPlant:
    """Replace plant `index` (its frames, bone or blend)."""
    return SetPlant(index, edit.plants[index], plant, f"change plant {index}")


def add_plants(edit: Edit, plants: tuple[Plant, ...], label: str = "add plants") -> Group:
    """Append several plants as one command (e.g. the detected ones)."""
    start = len(edit.plants)
    return Group(tuple(SetPlant(start + k, None, p) for k, p in enumerate(plants)), label)
