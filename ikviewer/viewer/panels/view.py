"""The View section: camera buttons and display switches."""

from __future__ import annotations

from imgui_bundle import imgui

from ikviewer.viewer import actions
from ikviewer.viewer.panels.widgets import (
    tip,
)
from ikviewer.viewer.requests import post
from ikviewer.viewer.state import AppState


def draw_view_section(state: AppState) -> None:
    """Camera buttons, display switches and the mouse/key help."""
    width = (imgui.get_content_region_avail().x - imgui.get_style().item_spacing.x) / 2.0
    if imgui.button("Frame (F)", imgui.ImVec2(width, 0)):
        post(state, actions.frame_scene)
    tip("Fit the skeleton and the ball in the view.")
    imgui.same_line()
    if imgui.button("Reset camera", imgui.ImVec2(width, 0)):
        post(state, actions.reset_camera)
    tip("Back to the default viewing angle, framing the skeleton.")
    display = state.view.display
    _, display.show_grid = imgui.checkbox("Grid", display.show_grid)
    tip("Show the ground grid.")
    imgui.same_line()
    _, display.show_axes = imgui.checkbox("Axes", display.show_axes)
    tip("Show the world axes (x red, y green, z blue).")
    imgui.same_line()
    _, display.show_joints = imgui.checkbox("Joints", display.show_joints)
    tip("Show a sphere at every joint.")
