"""The Mouse and keys section."""

from __future__ import annotations

from imgui_bundle import imgui

from ikviewer.viewer.panels.widgets import (
    GREY,
)
from ikviewer.viewer.state import AppState


def draw_help_section(state: AppState) -> None:
    """How to drive the viewer with the mouse and the keyboard."""
    for action, how in (
        ("Move the target", "drag the ball"),
        ("  nearer / farther", "wheel while dragging"),
        ("Orbit", "drag empty space, right-drag"),
        ("Pan", "middle-drag, Shift+drag"),
        ("Zoom", "wheel (toward the cursor)"),
        ("End / start bone", "click / Shift+click a bone"),
        ("  under the ball", "Alt+click / Alt+Shift+click"),
        ("Keys", "Space pause, R reset, F frame"),
        ("", "Esc cancel drag, Ctrl+Q quit"),
    ):
        imgui.text(action)
        imgui.same_line(130)
        imgui.text_colored(GREY, how)
