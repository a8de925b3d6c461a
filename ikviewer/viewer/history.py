"""Undo/redo of the viewer's edits (no GL): each step keeps the frame, pose, target and
goals from before and after it, so undo and redo put them back bit for bit.

A step opens when the user starts changing something (a drag, a typed target, a reset, a
goal added or removed) and takes in every IK frame that follows until the next change
opens the next step: a drag, and the solve that finishes it, are one step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_STEPS = 500


@dataclass(frozen=True)
class Snapshot:
    """What a step changes.

    Attributes:
        row: the clip row shown.
        values: (n_dofs,) that row's pose.
        target: (3,) the chain's ball.
        goals: the session's goals (frozen records).
        fixed: the fixed bones.
    """

    row: int
    values: np.ndarray
    target: np.ndarray
    goals: tuple
    fixed: frozenset

    def same_as(self, other: Snapshot) -> bool:
        """True when nothing differs."""
        return (self.row == other.row and np.array_equal(self.values, other.values)
                and np.array_equal(self.target, other.target)
                and _same_goals(self.goals, other.goals) and self.fixed == other.fixed)


def _same_goals(first: tuple, second: tuple) -> bool:
    """Goal records compared field by field (their arrays by value)."""
    if len(first) != len(second):
        return False
    for a, b in zip(first, second, strict=True):
        if a is b:
            continue
        for name in a.__dataclass_fields__:
            x, y = getattr(a, name), getattr(b, name)
            if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
                if x is None or y is None or not np.array_equal(x, y):
                    return False
            elif x != y:
                return False
    return True


@dataclass
class Step:
    """One undo step (`clip_op`: also one step of the clip edit's own history: keys,
    plants; undoing it undoes that too)."""

    label: str
    before: Snapshot
    after: Snapshot
    clip_op: bool = False


class PoseHistory:
    """The undo and redo stacks."""

    def __init__(self, limit: int = MAX_STEPS) -> None:
        self.limit = limit
        self._undo: list[Step] = []
        self._redo: list[Step] = []
        self._open = False

    @property
    def depth(self) -> int:
        """How many steps undo can take back."""
        return len(self._undo)

    @property
    def redo_depth(self) -> int:
        """How many steps redo can apply."""
        return len(self._redo)

    @property
    def last_label(self) -> str:
        """The label of the step undo would take back ('' when none)."""
        return self._undo[-1].label if self._undo else ""

    @property
    def open(self) -> bool:
        """True while the last step still takes in what follows."""
        return self._open

    def begin(self, label: str, before: Snapshot, clip_op: bool = False) -> None:
        """Open a new step starting from `before` (the redo stack is dropped)."""
        self._undo.append(Step(label, before, before, clip_op))
        del self._undo[: -self.limit]
        self._redo.clear()
        self._open = True

    def update(self, after: Snapshot) -> None:
        """The open step now ends at `after`."""
        if self._open and self._undo:
            self._undo[-1].after = after

    def seal(self) -> None:
        """Close the open step (a step that changed nothing is dropped)."""
        if self._open and self._undo and not self._undo[-1].clip_op and (
                self._undo[-1].before.same_as(self._undo[-1].after)):
            self._undo.pop()
        self._open = False

    def take_open(self) -> Step | None:
        """Remove the open step and return it (None when no step is open): a drag that
        becomes a clip key is recorded again as that key's step."""
        if not (self._open and self._undo):
            return None
        self._open = False
        return self._undo.pop()

    def undo(self) -> Step | None:
        """The step to take back (restore its `before`); None: nothing to undo."""
        self.seal()
        if not self._undo:
            return None
        step = self._undo.pop()
        self._redo.append(step)
        return step

    def redo(self) -> Step | None:
        """The step to apply again (restore its `after`); None: nothing to redo."""
        self.seal()
        if not self._redo:
            return None
        step = self._redo.pop()
        self._undo.append(step)
        return step

    def clear(self) -> None:
        """Forget everything (another file was opened)."""
        self._undo.clear()
        self._redo.clear()
        self._open = False
