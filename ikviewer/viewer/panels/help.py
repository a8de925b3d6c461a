"""The Mouse and keys section and the F1 help overlay (one table for both)."""

from __future__ import annotations

from imgui_bundle import imgui

from ikviewer.viewer.panels.widgets import GREY
from ikviewer.viewer.state import AppState

MOUSE_ROWS = (
    ("Move the target", "drag the ball"),
    ("  nearer / farther", "wheel while dragging"),
    ("Orbit", "drag empty space, right-drag"),
    ("Pan", "middle-drag, Shift+drag"),
    ("Zoom", "wheel (toward the cursor)"),
    ("End / start bone", "click / Shift+click a bone"),
    ("  under the ball", "Alt+click / Alt+Shift+click"),
    ("Reach, orient, pin, fix", "right-click a bone"),
    ("Delete a goal", "right-click its ball"),
)
KEY_ROWS = (
    ("Play / pause motion", "Space"),
    ("Step a frame", "Left / Right (hold to repeat)"),
    ("First / last frame", "Shift+Left / Shift+Right"),
    ("Undo / redo", "Ctrl+Z / Ctrl+Shift+Z, Ctrl+Y"),
    ("Pause the IK", "P"),
    ("Reset pose, frame view", "R, F"),
    ("Cancel a drag", "Esc"),
    ("Save clip, help, quit", "Ctrl+S, F1, Ctrl+Q"),
)


def _rows(rows: tuple[tuple[str, str], ...], column_px: float) -> None:
    for action, how in rows:
        imgui.text(action)
        imgui.same_line(column_px)
        imgui.text_colored(GREY, how)


def draw_help_section(state: AppState) -> None:
    """How to drive the viewer with the mouse and the keyboard (compact, in the panel)."""
    column = 130.0 * state.view.ui_scale
    _rows(MOUSE_ROWS, column)
    _rows(KEY_ROWS, column)


def draw_help_overlay(state: AppState) -> None:
    """F1: every mouse action and key in a window over the scene (F1 or Esc closes it)."""
    if not state.ui.show_help:
        return
    width, height = state.view.viewport_px
    imgui.set_next_window_pos(imgui.ImVec2(width / 2.0, height / 2.0), imgui.Cond_.always,
                              imgui.ImVec2(0.5, 0.5))
    imgui.set_next_window_bg_alpha(0.97)
    flags = (imgui.WindowFlags_.always_auto_resize | imgui.WindowFlags_.no_saved_settings
             | imgui.WindowFlags_.no_collapse | imgui.WindowFlags_.no_move)
    opened, state.ui.show_help = imgui.begin("Help (F1)", True, flags)
    if opened:
        column = 190.0 * state.view.ui_scale
        imgui.text("Mouse")
        imgui.separator()
        _rows(MOUSE_ROWS, column)
        imgui.spacing()
        imgui.text("Keys")
        imgui.separator()
        _rows(KEY_ROWS, column)
    imgui.end()
