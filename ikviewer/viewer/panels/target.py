"""The Target section: the ball's coordinates, pause, reset."""

from __future__ import annotations

import numpy as np
from imgui_bundle import imgui

from ikviewer.viewer import actions
from ikviewer.viewer.panels.widgets import (
    tip,
)
from ikviewer.viewer.requests import post
from ikviewer.viewer.state import AppState


def draw_target_section(state: AppState) -> None:
    """Target coordinates and the play/pause, reset and ball-to-effector buttons."""
    target = [float(v) for v in state.session.document.target_world]
    speed = max(float(getattr(state.session.document.chain, "reach", 1.0)) * 0.002, 1e-6)
    changed, target = imgui.drag_float3("Target", target, speed, 0.0, 0.0, "%.3f")
    tip("Target position X, Y, Z (world, file units). Drag to change, Ctrl+click to type.")
    if changed:
        post(state, actions.type_target, np.array(target))
    if imgui.is_item_deactivated_after_edit():
        post(state, actions.key_this_frame)  # typed or dragged: on a clip, a key
    width = (imgui.get_content_region_avail().x - imgui.get_style().item_spacing.x) / 2.0
    pause_label = "Resume IK (P)" if state.session.paused else "Pause IK (P)"
    if imgui.button(pause_label, imgui.ImVec2(width, 0)):
        post(state, actions.toggle_pause)
    tip("Pause or resume the IK iterations.")
    imgui.same_line()
    if imgui.button("Reset pose (R)", imgui.ImVec2(width, 0)):
        post(state, actions.reset_pose)
    tip("Back to the pose of the loaded frame (or the rest pose); the ball goes onto the end "
         "effector.")
    if imgui.button("Put ball at end effector", imgui.ImVec2(-1, 0)):
        post(state, actions.ball_to_effector)
    tip("Move the target onto the tip of the end bone.")
