"""Requests: the panels ask for changes; the loop applies them after drawing the panels.

A panel never changes the session itself: it posts `(action, args)` with `post`, and
`apply_requests` calls the actions (`ikviewer.viewer.actions`) once the frame's widgets are
drawn, so a change is seen by every panel at the same moment and every change of the
session goes through one place (where the undo history will see it).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ikviewer.viewer.state import AppState


def post(state: AppState, action: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
    """Ask for `action(state, *args, **kwargs)` to run when the loop applies the requests."""
    state.ui.requests.append((action, args, kwargs))


def apply_requests(state: AppState) -> int:
    """Run the posted requests in order (those they post run too); returns how many ran."""
    count = 0
    while state.ui.requests:
        pending = list(state.ui.requests)
        state.ui.requests.clear()
        for action, args, kwargs in pending:
            action(state, *args, **kwargs)
            count += 1
    return count
