"""The View section: camera buttons and display switches."""

from __future__ import annotations

import dataclasses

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
    draw_onion_controls(state)


def draw_onion_controls(state: AppState) -> None:
    """The onion skin setting: on/off, ghosts per side and the rows between them (a clip)."""
    if not actions.has_timeline(state):
        return
    onion = state.view.onion
    changed, enabled = imgui.checkbox("Onion skin", onion.enabled)
    tip("Show see-through ghosts of the pose a few frames before (blue) and after (green), "
        "so pops and arcs show while editing.")
    if not enabled:
        if changed:
            state.view.onion = dataclasses.replace(onion, enabled=False)
        return
    imgui.same_line()
    imgui.set_next_item_width(imgui.get_font_size() * 4.5)
    count_changed, count = imgui.slider_int("##onion count", onion.count, 1, 5, "%d each",
                                            imgui.SliderFlags_.always_clamp)
    tip("Ghosts on each side of the current frame (1 .. 5).")
    imgui.same_line()
    imgui.set_next_item_width(imgui.get_font_size() * 5.0)
    step_changed, step = imgui.slider_int("##onion step", onion.step, 1, 30, "every %d",
                                          imgui.SliderFlags_.always_clamp)
    tip("Frames between two ghosts (1 .. 30).")
    if changed or count_changed or step_changed:
        state.view.onion = dataclasses.replace(onion, enabled=enabled, count=count, step=step)
