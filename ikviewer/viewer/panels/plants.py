"""The Plants section: detect the feet's plants, plant a bone here, each plant's drift, and
the keys of the clip edit (from --edits or a recovery); plus the recovery prompt."""

from __future__ import annotations

from imgui_bundle import imgui

from ikviewer.viewer import actions
from ikviewer.viewer.lengths import metres_per_unit
from ikviewer.viewer.panels.widgets import GREY, tip, traced
from ikviewer.viewer.requests import post
from ikviewer.viewer.state import AppState

RECOVERY_POPUP = "Recover unsaved edits?"


def draw_plants_section(state: AppState) -> None:
    """Plants (bone, frames, drift before -> after, delete) and keys (frame, goals, delete)."""
    clip_edit = state.session.clip_edit
    if clip_edit is None:
        imgui.text_disabled("plants need a motion of several frames")
        return
    skeleton = state.session.document.skeleton
    width = (imgui.get_content_region_avail().x - imgui.get_style().item_spacing.x) / 2.0
    if imgui.button("Detect foot plants", imgui.ImVec2(width, 0)):
        post(state, actions.detect_foot_plants)
    traced(state, "Detect foot plants")
    tip("Find where each foot rests on the floor in the original clip and hold it there "
        "(one undo step).")
    imgui.same_line()
    end = skeleton.bones[state.session.document.chain.end].name
    if imgui.button(f"Plant {end} here", imgui.ImVec2(width, 0)):
        post(state, actions.add_plant_here, end)
    tip(f"Hold {end}'s tip over this frame +- 10 frames (blended in and out).")
    _draw_plant_feet_here(state, width)
    if state.ui.plants_note:
        imgui.push_text_wrap_pos(0.0)
        imgui.text_colored(GREY, state.ui.plants_note)
        imgui.pop_text_wrap_pos()
        tip("A key holds this foot there: the key wins, and the plant stops before its "
            "window (a key and a plant on one foot in one frame would be two goals).")
    report = clip_edit.report
    drifts = {i: r for i, r in enumerate(report.plants)} if report is not None else {}
    for i, plant in enumerate(clip_edit.edit.plants):
        imgui.push_id(f"plant{i}")
        _draw_plant_row(state, i, plant)
        if i in drifts:
            before = short_length(drifts[i].max_drift_before, skeleton)
            after = short_length(drifts[i].max_drift, skeleton)
            imgui.indent()
            imgui.text_colored(GREY, f"drift {before} -> {after}")
            imgui.unindent()
            tip("Largest distance of the tip from its plant point over the plant's frames, "
                "in the original clip -> in the edited clip.")
        imgui.pop_id()
    for i, key in enumerate(clip_edit.edit.keys):
        imgui.push_id(f"key{i}")
        bones = ", ".join(goal.bone for goal in key.goals)
        imgui.text(f"key {key.frame} (-{key.before}/+{key.after}): {bones}")
        imgui.same_line(imgui.get_window_width() - imgui.get_frame_height()
                        - imgui.get_style().window_padding.x)
        if imgui.small_button("x"):
            post(state, actions.remove_key, i)
        tip("Delete this key.")
        imgui.pop_id()
    if not clip_edit.edit.plants and not clip_edit.edit.keys:
        imgui.text_disabled("no plants or keys")


def draw_recovery_prompt(state: AppState) -> None:
    """When an unsaved edit of these same files was found: restore it, or discard it."""
    clip_edit = state.session.clip_edit
    if clip_edit is None or clip_edit.recovered is None:
        return
    if not imgui.is_popup_open(RECOVERY_POPUP):
        imgui.open_popup(RECOVERY_POPUP)
    opened, _ = imgui.begin_popup_modal(RECOVERY_POPUP, None,
                                        imgui.WindowFlags_.always_auto_resize)
    if not opened:
        return
    edit = clip_edit.recovered
    imgui.text(f"An unsaved edit of these files was found: {len(edit.keys)} keys, "
               f"{len(edit.plants)} plants.")
    if imgui.button("Restore", imgui.ImVec2(120, 0)):
        post(state, actions.answer_recovery, True)
        imgui.close_current_popup()
    traced(state, "recovery: Restore")
    tip("Apply the recovered keys and plants (one undo step).")
    imgui.same_line()
    if imgui.button("Discard##recovery", imgui.ImVec2(120, 0)):
        post(state, actions.answer_recovery, False)
        imgui.close_current_popup()
    traced(state, "recovery: Discard")
    tip("Delete the recovery file and start from the opened clip.")
    imgui.end_popup()


def _draw_plant_feet_here(state: AppState, width: float) -> None:
    """"Plant <foot> here" for each foot that is not the chain's end bone."""
    end = state.session.document.skeleton.bones[state.session.document.chain.end].name
    feet = [foot for foot in actions.plant_feet(state) if foot.bone != end]
    for k, foot in enumerate(feet):
        if k % 2:
            imgui.same_line()
        if imgui.button(f"Plant {foot.bone} here", imgui.ImVec2(width, 0)):
            post(state, actions.plant_foot_here, foot.bone)
        side = f"the {foot.side} foot" if foot.side else "this foot"
        tip(f"Hold {side} ({foot.bone}) over this frame +- 10 frames (blended in and out).")


def _draw_plant_row(state: AppState, index: int, plant: object) -> None:
    """One plant: its bone, its frames (drag or type either end; the timeline's strip
    drags them too), the toe pivot where the foot has a toe, and delete."""
    numbers = state.session.document.clip.frame_numbers
    imgui.align_text_to_frame_padding()
    imgui.text(plant.bone)  # type: ignore[attr-defined]
    imgui.same_line()
    imgui.set_next_item_width(imgui.get_font_size() * 7.0)
    live = state.ui.plant_drag
    shown = ([live[2], live[3]] if live is not None and live[0] == index
             else [plant.first, plant.last])  # type: ignore[attr-defined]
    changed, frames = imgui.drag_int2("##frames", shown, 0.25, int(numbers[0]),
                                      int(numbers[-1]))
    tip("The plant's first and last frames: drag either, or double-click to type "
        "(also: drag its ends on the timeline's strip). Applied when you let go.")
    if changed:
        state.ui.plant_drag = (index, "both", int(frames[0]), int(frames[1]))
    if imgui.is_item_deactivated_after_edit():
        live = state.ui.plant_drag
        if live is not None and live[0] == index:
            post(state, actions.set_plant_range, index, live[2], live[3])
        state.ui.plant_drag = None
    toe = actions.toe_pivot_bone(state, plant.bone)  # type: ignore[attr-defined]
    on_toe = toe is None and any(f.toe == plant.bone  # type: ignore[attr-defined]
                                 for f in actions.plant_feet(state))
    if toe is not None or on_toe:
        imgui.same_line()
        clicked, pivot = imgui.checkbox("toe", on_toe)
        tip("Toe pivot: plant the toe, so the heel can lift while the toe stays (off: the "
            "whole foot is planted).")
        if clicked:
            post(state, actions.set_plant_toe_pivot, index, pivot)
    imgui.same_line(imgui.get_window_width() - imgui.get_frame_height()
                    - imgui.get_style().window_padding.x)
    if imgui.small_button("x"):
        post(state, actions.remove_plant, index)
    tip("Delete this plant.")


def short_length(value: float, skeleton: object) -> str:
    """A length in metres (cm/mm) when the file says how long a unit is, else in units."""
    scale = metres_per_unit(skeleton)  # type: ignore[arg-type]
    if not scale:
        return f"{value:.3g} units"
    metres = value * scale
    return f"{metres * 100:.3g} cm" if metres >= 0.01 else f"{metres * 1000:.3g} mm"
