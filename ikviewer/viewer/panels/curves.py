"""The Curves section (ImPlot): the joint angles of the bone under edit (or the one picked)
over the clip, original and edited, with the limit band, the keys (their frames and fade
windows) and the plants marked. It follows the current frame over a span the mouse wheel
zooms, or lets the plot be panned and zoomed freely (wheel, drag; double-click fits), and it
can be popped out into its own resizable window."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from imgui_bundle import imgui, implot

from ikviewer.viewer import actions
from ikviewer.viewer.panels.widgets import GREY, tip
from ikviewer.viewer.state import AppState

MAX_EDITED_DOTS = 60  # more edited frames than this: the two curves say it, no dots
PANEL_PLOT_HEIGHT_PX = 260.0
WINDOW_SIZE_PX = (760.0, 360.0)
MIN_SPAN, MAX_SPAN = 10, 100000
KEY_COLOUR = imgui.ImVec4(1.0, 0.72, 0.25, 1.0)
PLANT_COLOURS = (imgui.ImVec4(0.35, 0.60, 1.0, 1.0), imgui.ImVec4(0.40, 0.90, 0.50, 1.0))


class CurveMarks(NamedTuple):
    """What the plot marks (frame numbers).

    Attributes:
        keys: (key frame, first frame of its window, last frame of its window) per key.
        plants: (bone, first frame, last frame) per plant.
    """

    keys: tuple[tuple[int, int, int], ...]
    plants: tuple[tuple[str, int, int], ...]


def bone_under_edit(state: AppState) -> int | None:
    """The bone being edited: the one whose joint value was last typed or dragged, else the
    bone with DOFs whose values at the current frame differ most from the original's (the
    joint an IK drag or a key turned most), else None (nothing edited at this frame)."""
    if state.ui.edited_bone is not None:
        return state.ui.edited_bone
    document = state.session.document
    skeleton = document.skeleton
    change = np.abs(document.values - document.clip.original[document.row])
    change = np.where(skeleton.rotation_mask(), change, 0.0)
    if not np.any(change > 1e-9):
        return None
    per_bone = np.add.reduceat(change, skeleton.dof_start[:-1]) if change.size else change
    counts = np.diff(skeleton.dof_start)
    per_bone = np.where(counts > 0, per_bone, 0.0)
    return int(np.argmax(per_bone))


def curve_bone(state: AppState) -> int:
    """The bone whose curves show: the one picked in the section, else the bone under edit,
    else the chain's end bone."""
    picked = state.ui.curve_bone
    if picked is not None and 0 <= picked < state.session.document.skeleton.n_bones:
        return picked
    editing = bone_under_edit(state)
    return int(state.session.document.chain.end) if editing is None else editing


def curve_marks(state: AppState) -> CurveMarks:
    """The keys (with their windows cut at the clip's ends) and plants of the clip edit."""
    clip_edit = state.session.clip_edit
    if clip_edit is None:
        return CurveMarks((), ())
    numbers = state.session.document.clip.frame_numbers
    first, last = int(numbers[0]), int(numbers[-1])
    keys = tuple((k.frame, max(first, k.frame - k.before), min(last, k.frame + k.after))
                 for k in clip_edit.edit.keys)
    plants = tuple((p.bone, p.first, p.last) for p in clip_edit.edit.plants)
    return CurveMarks(keys, plants)


def follow_limits(frame: float, span: float, first: float, last: float) -> tuple[float, float]:
    """The x range (frame numbers) of `span` frames around `frame`, kept inside the clip
    (the whole clip when it is shorter than the span)."""
    span = float(np.clip(span, MIN_SPAN, MAX_SPAN))
    if last - first <= span:
        return first, last
    low = min(max(frame - span / 2.0, first), last - span)
    return low, low + span


def zoomed_span(span: float, wheel: float) -> float:
    """The span after `wheel` notches (up: fewer frames), inside MIN_SPAN..MAX_SPAN."""
    return float(np.clip(span * 0.8 ** wheel, MIN_SPAN, MAX_SPAN))


def draw_curves_section(state: AppState) -> None:
    """The section in the side panel (or a note and a button when popped out)."""
    if state.ui.curves_window:
        imgui.text_colored(GREY, "The curves are in their own window.")
        if imgui.button("Put them back here"):
            state.ui.curves_window = False
        tip("Close the curves window and show the plot in this section again.")
        return
    _draw_curves(state, PANEL_PLOT_HEIGHT_PX)


def draw_curves_window(state: AppState) -> None:
    """The popped-out curves: a movable, resizable window whose plot fills it."""
    if not state.ui.curves_window:
        return
    # First shown over the lower part of the scene, above the timeline, clear of the panels.
    left, right = actions.free_region_px(state)
    height = float(state.view.viewport_px[1]) - state.ui.timeline_height_px
    size = imgui.ImVec2(min(WINDOW_SIZE_PX[0], max(right - left - 20.0, 200.0)),
                        min(WINDOW_SIZE_PX[1], max(height * 0.5, 150.0)))
    imgui.set_next_window_pos(imgui.ImVec2(left + 10.0, height - size.y - 10.0),
                              imgui.Cond_.first_use_ever)
    imgui.set_next_window_size(size, imgui.Cond_.first_use_ever)
    expanded, still_open = imgui.begin("Curves##window", True)
    if expanded:
        _draw_curves(state, -1.0)
    imgui.end()
    if not still_open:
        state.ui.curves_window = False


def _draw_controls(state: AppState, bone_name: str) -> None:
    """The bone combo and "Pop out" on one line, "Follow frame" and the span under them."""
    skeleton = state.session.document.skeleton
    picked = state.ui.curve_bone
    style = imgui.get_style()
    button_w = (imgui.calc_text_size("Pop out").x + 2 * style.frame_padding.x
                if not state.ui.curves_window else 0.0)
    spacing = style.item_spacing.x if button_w else 0.0
    imgui.set_next_item_width(max(imgui.get_content_region_avail().x - button_w - spacing,
                                  imgui.get_font_size() * 4.0))
    label = bone_name if picked is not None else f"{bone_name} (edited)"
    if imgui.begin_combo("##curve bone", label):
        if imgui.selectable("follow the edit", picked is None)[0]:
            state.ui.curve_bone = None
        for bone in skeleton.bones:
            if bone.dofs and imgui.selectable(bone.name, picked == bone.index)[0]:
                state.ui.curve_bone = bone.index
        imgui.end_combo()
    tip("The bone whose joint angles show: \"follow the edit\" shows the bone being edited "
        "(the joint typed or dragged, or the one an IK drag or key turned most).")
    if button_w:
        imgui.same_line()
        if imgui.button("Pop out"):
            state.ui.curves_window = True
        tip("Show the curves in their own window (drag its corner to enlarge it).")
    _, state.ui.curves_follow = imgui.checkbox("Follow frame", state.ui.curves_follow)
    tip("Keep the current frame in the middle (the mouse wheel over the plot zooms the span). "
        "Off: drag to scroll, wheel to zoom, double-click to fit the whole clip.")
    if state.ui.curves_follow:
        imgui.same_line()
        imgui.text_colored(GREY, f"{state.ui.curves_span:.0f} frames")


def _draw_curves(state: AppState, height_px: float) -> None:
    document = state.session.document
    clip = document.clip
    skeleton = document.skeleton
    bone = skeleton.bones[curve_bone(state)]
    _draw_controls(state, bone.name)
    if not bone.dofs or clip.n_frames < 2:
        imgui.text_disabled(f"{bone.name}: " + ("no joint angles" if not bone.dofs
                                                else "one frame"))
        return
    columns = skeleton.dof_slice(bone.index)
    frames = np.asarray(clip.frame_numbers, dtype=float)
    current = float(document.frame if document.frame is not None else frames[0])
    limits = skeleton.limits()[columns]
    flags = implot.Flags_.no_menus | implot.Flags_.no_mouse_text | implot.Flags_.no_box_select
    if not implot.begin_plot(f"##curves {bone.name}", imgui.ImVec2(-1, height_px), flags):
        return
    axis_flags = implot.AxisFlags_.no_menus
    implot.setup_axes("frame", "deg", axis_flags,
                      axis_flags | (implot.AxisFlags_.auto_fit if state.ui.curves_follow else 0))
    if state.ui.curves_follow:
        low, high = follow_limits(current, state.ui.curves_span, frames[0], frames[-1])
        implot.setup_axis_limits(implot.ImAxis_.x1, low, high, implot.Cond_.always)
    implot.setup_legend(implot.Location_.north,
                        implot.LegendFlags_.horizontal | implot.LegendFlags_.outside)
    edited_rows = np.flatnonzero(clip.changed_rows())
    quiet = implot.Spec()
    quiet.flags = implot.ItemFlags_.no_legend
    scale_values = []
    for k, dof in enumerate(bone.dofs):
        name = str(getattr(dof, "value", dof))
        scale = 180.0 / math.pi if name.startswith("r") else 1.0
        original = clip.original[:, columns][:, k] * scale
        edited = clip.values[:, columns][:, k] * scale
        scale_values.append(edited)
        low_limit, high_limit = limits[k] * scale
        if math.isfinite(low_limit) and math.isfinite(high_limit):
            band = implot.Spec()
            band.fill_alpha = 0.10
            band.flags = implot.ItemFlags_.no_legend
            implot.plot_shaded(f"##{name} limits", frames[[0, -1]],
                               np.array([low_limit, low_limit]),
                               np.array([high_limit, high_limit]), band)
        original_style = implot.Spec()
        original_style.flags = implot.ItemFlags_.no_legend
        original_style.line_color = imgui.ImVec4(0.6, 0.6, 0.65, 0.7)
        implot.plot_line(f"##{name} original", frames, original, original_style)
        implot.plot_line(name, frames, edited)
        if 0 < edited_rows.size <= MAX_EDITED_DOTS:
            implot.plot_scatter(f"##{name} edited", frames[edited_rows],
                                edited[edited_rows], quiet)
    _draw_marks(state, np.concatenate(scale_values))
    current_style = implot.Spec()
    current_style.flags = implot.ItemFlags_.no_legend
    current_style.line_color = imgui.ImVec4(1.0, 1.0, 1.0, 0.8)
    implot.plot_inf_lines("##frame", np.array([current]), current_style)
    if state.ui.curves_follow and implot.is_plot_hovered():
        wheel = imgui.get_io().mouse_wheel
        if wheel:
            state.ui.curves_span = zoomed_span(state.ui.curves_span, wheel)
    implot.end_plot()
    tip(f"{bone.name}'s joint angles (degrees; lengths in file units): the original (grey) "
        "and the edited curve per DOF, the limit band, the current frame (white line), keys "
        "(amber lines, their fade windows shaded) and plants (blue left, green right bands).")


def _draw_marks(state: AppState, values: np.ndarray) -> None:
    """Keys (lines at their frames, their windows shaded) and plants (bands), under the
    curves' value range."""
    marks = curve_marks(state)
    if not marks.keys and not marks.plants:
        return
    finite = values[np.isfinite(values)]
    low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    pad = max(1.0, 0.05 * (high - low))
    low, high = low - pad, high + pad
    if marks.keys:
        key_line = implot.Spec()
        key_line.line_color = KEY_COLOUR
        implot.plot_inf_lines("keys", np.array([float(k[0]) for k in marks.keys]), key_line)
        window = implot.Spec()
        window.fill_color = KEY_COLOUR
        window.fill_alpha = 0.12
        window.flags = implot.ItemFlags_.no_legend
        for _, first, last in marks.keys:
            implot.plot_shaded("##key window", np.array([first, last], dtype=float),
                               np.array([low, low]), np.array([high, high]), window)
    sides: dict[str, int] = {}
    for bone, first, last in marks.plants:
        side = sides.setdefault(bone, len(sides) % len(PLANT_COLOURS))
        band = implot.Spec()
        band.fill_color = PLANT_COLOURS[side]
        band.fill_alpha = 0.45
        implot.plot_shaded(f"plant {bone}", np.array([first, last], dtype=float),
                           np.array([low, low]), np.array([low + 0.08 * (high - low)] * 2),
                           band)
