"""Overlays over the scene: the error message and the hover tooltip."""

from __future__ import annotations

from imgui_bundle import imgui

from ikviewer.viewer.panels.widgets import (
    RED,
    tip,
)
from ikviewer.viewer.state import AppState


def draw_error_overlay(state: AppState) -> None:
    """The last error (e.g. "path:line: message"), in red at the bottom of the scene."""
    if not state.ui.error_message:
        return
    width, height = state.view.viewport_px
    imgui.set_next_window_pos(imgui.ImVec2(width / 2.0, height - 12.0), imgui.Cond_.always,
                              imgui.ImVec2(0.5, 1.0))
    imgui.set_next_window_size_constraints(imgui.ImVec2(200, 0), imgui.ImVec2(width * 0.5, 400))
    flags = (imgui.WindowFlags_.no_title_bar | imgui.WindowFlags_.always_auto_resize
             | imgui.WindowFlags_.no_saved_settings | imgui.WindowFlags_.no_move
             | imgui.WindowFlags_.no_focus_on_appearing)
    imgui.begin("##error", None, flags)
    imgui.push_text_wrap_pos(width * 0.5 - 16.0)
    imgui.text_colored(RED, state.ui.error_message)
    imgui.pop_text_wrap_pos()
    if imgui.small_button("Dismiss"):
        state.ui.error_message = ""
    tip("Hide this message.")
    imgui.end()


def draw_hover_tooltip(state: AppState) -> None:
    """Name the bone under the cursor (or explain the ball) in a tooltip."""
    if state.ui.drag is not None or imgui.get_io().want_capture_mouse:
        return
    if state.ui.hovered_handle is not None:
        imgui.set_tooltip("Target: drag to move it (wheel while dragging: depth)\n"
                          "Alt+click: pick the bone under the ball")
    elif state.ui.hovered_bone is not None:
        name = state.session.document.loaded.skeleton.bones[state.ui.hovered_bone].name
        imgui.set_tooltip(f"{name}  #{state.ui.hovered_bone}\n"
                          "click: end bone   shift/ctrl-click: start bone")
