"""`AppState`: the viewer's three state objects (session, view, UI), one job each."""

from __future__ import annotations

from dataclasses import dataclass, field

from ikviewer.viewer.session import ViewerSession
from ikviewer.viewer.ui import UiState
from ikviewer.viewer.view import ViewState

HISTORY_SECONDS = 6.0


@dataclass
class AppState:
    """Everything the viewer knows. The loop owns it.

    Attributes:
        session: what is edited and the IK on it (core objects, no GL): changed only through
            `ikviewer.viewer.actions`.
        view: camera, display options, window sizes, the scene last drawn.
        ui: the drag, hover, messages, widget text and the panels' requests.
    """

    session: ViewerSession
    view: ViewState
    ui: UiState = field(default_factory=UiState)
