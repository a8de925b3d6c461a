"""The Goals section (every goal with its bone, kind, error, weight and a delete button; the
posture weight; fixed bones) and the right-click context menu that adds goals."""

from __future__ import annotations

import math

import numpy as np
from imgui_bundle import imgui

from ikviewer.kinematics.rotations import euler_to_matrix, matrix_to_euler
from ikviewer.viewer import actions
from ikviewer.viewer.goals import ViewerGoalKind, is_limb_middle
from ikviewer.viewer.lengths import metres_per_unit
from ikviewer.viewer.panels.pose_menu import draw_pose_menu_items
from ikviewer.viewer.panels.widgets import GREY, format_length, shown_error, tip, traced
from ikviewer.viewer.picking import HitKind
from ikviewer.viewer.requests import post
from ikviewer.viewer.state import AppState

CONTEXT_POPUP = "##context"


def draw_goals_section(state: AppState) -> None:
    """The goals list (goals mode), the posture weight and the fixed bones."""
    session = state.session
    skeleton = session.document.skeleton
    epsilon = float(session.params.epsilon)
    if not session.goals_mode:
        imgui.text_wrapped("Right-click a bone to reach with it, orient it, pin it or fix it.")
    reports = actions.goal_reports(state)
    for i, (goal, report) in enumerate(zip(session.goals, reports, strict=False)):
        imgui.push_id(i)
        colour = GREY if report.reached else imgui.ImVec4(1.0, 0.8, 0.3, 1.0)
        imgui.text(f"{i}  {goal.bone or 'body'}")
        imgui.same_line()
        imgui.text_colored(GREY, goal.kind.value)
        imgui.same_line(imgui.get_window_width() - imgui.get_frame_height()
                        - imgui.get_style().window_padding.x)
        if imgui.small_button("x"):
            post(state, actions.delete_goal, i)
        tip("Delete this goal (none left that reaches or orients: back to the chain).")
        imgui.set_next_item_width(imgui.get_content_region_avail().x * 0.4)
        changed, weight = imgui.slider_float("##weight", float(goal.weight), 0.01, 100.0,
                                             "w %.2f", imgui.SliderFlags_.logarithmic
                                             | imgui.SliderFlags_.always_clamp)
        tip("The goal's weight: how much it counts against the others (pins default to 10).")
        if changed:
            post(state, actions.set_goal_weight, i, weight)
        errors = []
        if report.position_error is not None:
            errors.append(short_error(shown_error(report.position_error, epsilon), skeleton))
        if report.orientation_error_deg is not None:
            errors.append(f"{report.orientation_error_deg:.2g} deg")
        imgui.same_line()
        imgui.text_colored(colour, "  ".join(errors))
        tip("The goal's error: the tip's distance from its target (file units: "
            f"{format_length(report.position_error or 0.0, skeleton, epsilon)}) and the "
            "angle from "
            "its target rotation.")
        if goal.rotation_world is not None and goal.kind is ViewerGoalKind.ORIENT:
            _rotation_entry(state, i, goal.rotation_world)
        imgui.pop_id()
    changed, posture = imgui.slider_float("Posture", float(session.posture_weight), 0.0, 1.0,
                                          "%.2f", imgui.SliderFlags_.always_clamp)
    tip(("Pull toward the rest pose (the --goals file's posture reference)"
         if session.posture_reference == "rest" else "Pull toward the pose a solve starts from")
        + ", so long chains stay natural (goals mode; 0: off).")
    if changed:
        post(state, actions.set_posture_weight, posture)
    if session.fixed:
        imgui.text_colored(GREY, "fixed: " + ", ".join(sorted(session.fixed)))
        tip("Bones whose joints never move. Right-click one to unfix it.")
    if session.goals_mode and imgui.button("Back to the chain", imgui.ImVec2(-1, 0)):
        post(state, actions.clear_goals)
    tip("Remove every goal and fixed bone: the start/end chain and its ball again.")


def _rotation_entry(state: AppState, index: int, rotation: np.ndarray) -> None:
    """The orientation target as world X, Y, Z angles (degrees), typed or dragged."""
    angles = [math.degrees(a) for a in matrix_to_euler(rotation, "XYZ")]
    imgui.set_next_item_width(-1)
    changed, angles = imgui.drag_float3("##rotation", angles, 0.5, -180.0, 180.0, "%.1f deg")
    traced(state, f"goal {index} rotation")
    tip("The target rotation of the bone, world X, Y, Z angles in degrees (Ctrl+click to "
        "type).")
    if changed:
        post(state, actions.set_goal_rotation, index,
             euler_to_matrix(np.radians(np.asarray(angles, dtype=float)), "XYZ"))
    if imgui.is_item_deactivated_after_edit():
        post(state, actions.key_this_frame)  # typed or dragged: on a clip, a key


def draw_context_menu(state: AppState) -> None:
    """The right-click menu: goals on a bone, or delete on a handle."""
    if state.ui.context is not None:
        state.ui.context_menu = state.ui.context
        state.ui.context = None
        imgui.open_popup(CONTEXT_POPUP)
    if not imgui.begin_popup(CONTEXT_POPUP):
        return
    hit = state.ui.context_menu
    session = state.session
    if hit is not None and hit.kind is HitKind.BONE:
        bone = session.document.skeleton.bones[hit.id].name
        imgui.text_colored(GREY, bone)
        imgui.separator()
        _draw_bone_items(state, bone)
    elif hit is not None and hit.kind is HitKind.HANDLE:
        goals = session.goals
        label = f"goal {hit.id}: {goals[hit.id].bone}" if hit.id < len(goals) else "target"
        imgui.text_colored(GREY, label)
        imgui.separator()
        if imgui.menu_item_simple("Delete goal", enabled=hit.id < len(goals)):
            post(state, actions.delete_goal, hit.id)
        traced(state, "menu: Delete goal")
        # The ball sits on its bone's tip (the chain's on the hand) and hides it: the bone's
        # own items are here too, so a right-click there is not a dead end.
        bone = goals[hit.id].bone if hit.id < len(goals) else \
            session.document.skeleton.bones[session.document.chain.end].name
        if bone and session.document.skeleton.has_bone(bone):
            imgui.separator()
            imgui.text_colored(GREY, bone)
            _draw_bone_items(state, bone)
    else:
        imgui.text_colored(GREY, "right-click a bone to add goals")
        balanced = any(g.kind is ViewerGoalKind.BALANCE for g in session.goals)
        if imgui.menu_item_simple("Balance", selected=balanced):
            post(state, actions.set_balance, not balanced)
        tip("Keep the centre of mass over the pinned feet (shown on the floor, with the "
            "support polygon): pin the feet, then drag a hand.")
    imgui.end_popup()


def _draw_bone_items(state: AppState, bone: str) -> None:
    """The context menu's items for `bone`: goals, pins, fix, and the pose items."""
    session = state.session
    for label, kind, help_text in (
        ("Reach with this bone", ViewerGoalKind.REACH, "Add a ball at the bone's tip."),
        ("Orient this bone", ViewerGoalKind.ORIENT,
         "Hold the bone's rotation; set it in the Goals section."),
        ("Pin position", ViewerGoalKind.PIN_POSITION, "Hold the bone's tip where it is."),
        ("Pin pose", ViewerGoalKind.PIN_POSE, "Hold the bone's tip and rotation."),
    ):
        if imgui.menu_item_simple(label):
            post(state, actions.add_goal, kind, bone)
        traced(state, f"menu: {label}")
        tip(help_text)
    limb = is_limb_middle(session.document.skeleton, bone)
    if imgui.menu_item_simple("Pole target", enabled=limb):
        post(state, actions.add_goal, ViewerGoalKind.POLE, bone)
    tip("Bend this knee or elbow towards a handle (placed in front of it, where it bends "
        "now)." if limb else "Needs a limb's middle bone (a knee or elbow).")
    if imgui.menu_item_simple("Aim at"):
        post(state, actions.add_goal, ViewerGoalKind.AIM, bone)
    tip("Point this bone at a handle placed along it (a head that looks at something).")
    pinned = any(g.bone == bone and g.kind.is_pin for g in session.goals)
    if imgui.menu_item_simple("Unpin", enabled=pinned):
        post(state, actions.unpin, bone)
    fixed = bone in session.fixed
    if imgui.menu_item_simple("Unfix" if fixed else "Fix"):
        post(state, actions.set_fixed, bone, not fixed)
    tip("A fixed bone's joints never move.")
    draw_pose_menu_items(state, bone)


def short_error(value: float, skeleton: object) -> str:
    """A small distance, short: metres (um, mm, cm) where the file says, else file units."""
    scale = metres_per_unit(skeleton)  # type: ignore[arg-type]
    if value == 0.0:
        return "0"
    if not scale:
        return f"{value:.2g} u"
    metres = value * scale
    if metres < 1e-3:
        return f"{metres * 1e6:.2g} \u00b5m"
    return f"{metres * 1e3:.2g} mm" if metres < 0.01 else f"{metres * 100:.3g} cm"
