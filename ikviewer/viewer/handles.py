"""Handles: the things in the scene the mouse can grab (target balls, pins, gizmos).

The session lists its handles every frame (`actions.handles`); the scene draws them all and
picking tests them all, so a new kind of goal only adds handles to that list.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np


class HandleKind(str, Enum):
    """What a handle looks like and how a drag moves it."""

    BALL = "ball"  # a position target: drag it in the camera-facing plane
    PIN = "pin"  # a pinned bone's tip: drawn, not dragged
    GIZMO = "gizmo"  # an orientation target: the rotation gizmo sits on it


@dataclass(frozen=True)
class Handle:
    """One grabbable thing in the scene.

    Attributes:
        kind: ball, pin or gizmo.
        centre_world: (3,) where it is, world, file units.
        radius: its drawn radius, world, file units.
        state: its colour state ("converged", "moving", "unreachable" or "paused").
        goal: index of the goal it belongs to in the session's list (-1: none).
        draggable: a drag moves it (pins are drawn only).
    """

    kind: HandleKind
    centre_world: np.ndarray
    radius: float
    state: str
    goal: int = -1
    draggable: bool = True
