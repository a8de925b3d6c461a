"""Widgets and pure helpers the panels share (tooltips, log sliders, bone pickers, columns)."""

from __future__ import annotations

import math
from typing import NamedTuple

from imgui_bundle import imgui

from ikviewer.model import Skeleton
from ikviewer.viewer import actions
from ikviewer.viewer.lengths import format_length, shown_error  # noqa: F401 (re-exported)
from ikviewer.viewer.state import AppState
from ikviewer.viewer.tooltips import tooltip_origin
from ikviewer.viewer.ui import UiState

PANEL_FLAGS = (
    imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize | imgui.WindowFlags_.no_saved_settings
)


RED = imgui.ImVec4(1.0, 0.42, 0.38, 1.0)
AMBER = imgui.ImVec4(1.0, 0.78, 0.35, 1.0)


GREY = imgui.ImVec4(0.65, 0.67, 0.72, 1.0)


LABEL_WIDTH = 0.42  # fraction of the panel width for widget labels


class BoneItem(NamedTuple):
    """One entry of a bone picker.

    Attributes:
        index: bone index.
        label: what the list shows ("name  #index").
        depth: depth in the tree (root 0), for indentation.
    """

    index: int
    label: str
    depth: int


def bone_items(skeleton: Skeleton, filter_text: str = "") -> list[BoneItem]:
    """Bones in tree order with their depth; only names containing `filter_text` (any case)."""
    depths = skeleton.cached(
        "viewer.bone_depths",
        lambda: [len(skeleton.ancestors(i)) - 1 for i in range(skeleton.n_bones)],
    )
    needle = filter_text.strip().lower()
    return [
        BoneItem(bone.index, f"{bone.name}  #{bone.index}", depths[bone.index])
        for bone in skeleton.bones
        if needle in bone.name.lower()
    ]


def length_slider_range(reach: float, low: float, high: float) -> tuple[float, float]:
    """A logarithmic slider's (min, max) as fractions of the chain's reach (never zero)."""
    scale = reach if math.isfinite(reach) and reach > 0 else 1.0
    return scale * low, scale * high


def log_slider_value(exponent: float, low: float, high: float) -> float:
    """The value a logarithmic slider at `exponent` (log10) picks: two significant digits
    (so that decades such as 1e-4 are exact), within [low, high]."""
    value = float(f"{10.0 ** float(exponent):.2g}")
    return min(max(value, low), high)


def exact_log_value(typed: float, low: float, high: float) -> float | None:
    """A typed value for a log slider over [low, high]: clamped into the range, or None when
    it is not a positive finite number (then nothing changes)."""
    try:
        number = float(typed)
    except (TypeError, ValueError, OverflowError):
        return None
    if not math.isfinite(number) or number <= 0.0:
        return None
    return min(max(number, low), high)


def tip(text: str) -> None:
    """The hovered widget's tooltip (placed clear of the timeline)."""
    if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
        show_tooltip(text)


TIMELINE_WINDOW = "##timeline"


def show_tooltip(text: str) -> None:
    """A tooltip beside the mouse that never covers the timeline (`tooltips.tooltip_origin`;
    the timeline's top edge as ImGui last placed that window)."""
    io, style = imgui.get_io(), imgui.get_style()
    text_size = imgui.calc_text_size(text)
    size = (text_size.x + 2.0 * style.window_padding.x, text_size.y + 2.0 * style.window_padding.y)
    display = (io.display_size.x, io.display_size.y)
    keep_above = display[1]
    timeline = imgui.internal.find_window_by_name(TIMELINE_WINDOW)
    if timeline is not None and (timeline.active or timeline.was_active):
        keep_above = timeline.pos.y
    x, y = tooltip_origin((io.mouse_pos.x, io.mouse_pos.y), size, display, keep_above)
    imgui.set_next_window_pos(imgui.ImVec2(x, y))
    imgui.set_tooltip(text)


def traced(state: AppState, name: str) -> None:
    """Report the last widget's rect under `name` in the trace (when it is visible), so that
    window tests and the soak can aim real X input at it."""
    if imgui.is_item_visible():
        low, high = imgui.get_item_rect_min(), imgui.get_item_rect_max()
        state.ui.widget_rects[name] = (low.x, low.y, high.x, high.y)


def clamp_typed(label: str, value: float, low: float, high: float) -> tuple[float, str]:
    """The one rule for every typed value: clamp it into the slider's [low, high] and say so.

    Returns:
        (the value used, a note such as "Step: 17 is outside 0.01 .. 1, clamped to 1", or ""
        when the value was in range).
    """
    used = min(max(value, low), high)
    if used == value:
        return used, ""
    name = label.split("##")[0] or label.split("##")[-1]
    return used, f"{name}: {value:g} is outside {low:g} .. {high:g}, clamped to {used:g}"


def show_clamp_note(ui: UiState, label: str, changed: bool, note: str) -> None:
    """Remember the note of the widget `label` when it changed; draw it under the widget."""
    if changed:
        ui.clamp_note = (label, note) if note else None
    if ui.clamp_note is not None and ui.clamp_note[0] == label:
        imgui.push_text_wrap_pos(0.0)
        imgui.text_colored(AMBER, ui.clamp_note[1])
        imgui.pop_text_wrap_pos()


def clamped_slider_float(ui: UiState, label: str, value: float, low: float, high: float,
                         fmt: str, help_text: str, logarithmic: bool = False) -> tuple[bool, float]:
    """A float slider whose Ctrl+click-typed values follow `clamp_typed` (with the note)."""
    flags = imgui.SliderFlags_.logarithmic if logarithmic else 0
    changed, picked = imgui.slider_float(label, value, low, high, fmt, flags)
    tip(f"{help_text} Ctrl+click to type a value ({low:g} .. {high:g}).")
    note = ""
    if changed:
        picked, note = clamp_typed(label, float(picked), low, high)
    show_clamp_note(ui, label, changed, note)
    return changed and picked != value, picked


def clamped_slider_int(ui: UiState, label: str, value: int, low: int, high: int, fmt: str,
                       help_text: str, logarithmic: bool = False) -> tuple[bool, int]:
    """An int slider whose Ctrl+click-typed values follow `clamp_typed` (with the note)."""
    flags = imgui.SliderFlags_.logarithmic if logarithmic else 0
    changed, picked = imgui.slider_int(label, value, low, high, fmt, flags)
    tip(f"{help_text} Ctrl+click to type a value ({low} .. {high}).")
    note = ""
    if changed:
        used, note = clamp_typed(label, float(picked), float(low), float(high))
        picked = int(used)
    show_clamp_note(ui, label, changed, note)
    return changed and picked != value, picked


def log_slider(ui: UiState, label: str, value: float, low: float, high: float,
               help_text: str) -> tuple[bool, float]:
    """A slider over [low, high] (low > 0) on a log10 scale, showing the value as 1.0e-03;
    Ctrl+click opens a small box to type an exact value (`exact_log_value` checks it).

    ImGui's own logarithmic mode takes its "near zero" threshold from the format's
    precision, which is 10 for "%e" formats: such a slider jumps to 10 at the first touch.
    So this one slides the exponent and displays the value as plain text. ImGui's own
    Ctrl+click would type the exponent, so the slider has no text input and Ctrl+click
    opens the popup instead (the slider ignores that click and any drag while it is open).
    """
    popup = f"{label}##exact"
    exponent = math.log10(min(max(value, low), high))
    changed, exponent = imgui.slider_float(label, exponent, math.log10(low), math.log10(high),
                                           f"{value:.1e}", imgui.SliderFlags_.no_input)
    tip(f"{help_text} Ctrl+click to type an exact value.")
    if imgui.is_item_activated() and imgui.get_io().key_ctrl:
        imgui.open_popup(popup)
    if imgui.is_popup_open(popup):
        changed = False  # the Ctrl+click (and a drag after it) does not slide
    typed = exact_entry(popup, label, value, low, high)
    if typed is not None:
        show_clamp_note(ui, label, True, clamp_typed(label, typed[0], low, high)[1])
        return typed[1] != value, typed[1]
    show_clamp_note(ui, label, changed, "")
    if not changed:
        return False, value
    picked = log_slider_value(exponent, low, high)
    return picked != value, picked


def exact_entry(popup: str, label: str, value: float, low: float, high: float) -> tuple[
    float, float
] | None:
    """The Ctrl+click box of a log slider: (typed, accepted) when Enter is pressed, else None."""
    if not imgui.begin_popup(popup):
        return None
    close_on_escape()
    accepted: tuple[float, float] | None = None
    imgui.text(f"{label}: type a value, Enter applies")
    if imgui.is_window_appearing():
        imgui.set_keyboard_focus_here()
    imgui.set_next_item_width(imgui.get_font_size() * 10.0)
    entered, typed = imgui.input_double(
        "##value", value, 0.0, 0.0, "%.6g",
        imgui.InputTextFlags_.enter_returns_true | imgui.InputTextFlags_.chars_scientific,
    )
    tip(f"A positive number such as 2.5e-4; values outside {low:.2g} .. {high:.2g} are "
         "clamped to the slider's range. Enter applies, Esc cancels.")
    if entered:
        used = exact_log_value(typed, low, high)
        if used is not None:
            accepted = (float(typed), used)
            imgui.close_current_popup()
    imgui.text_colored(GREY, f"positive, {low:.2g} .. {high:.2g}")
    imgui.end_popup()
    return accepted


def section(title: str, help_text: str, default_open: bool = True,
            state: AppState | None = None) -> bool:
    """A collapsing header with a tooltip; True while it is open (with `state`: in the
    trace's widgets as "section: TITLE")."""
    flags = imgui.TreeNodeFlags_.default_open if default_open else 0
    opened = imgui.collapsing_header(title, flags)
    if state is not None:
        traced(state, f"section: {title}")
    tip(f"{help_text} Click to fold or unfold.")
    return opened


def close_on_escape() -> None:
    """Esc closes the open combo (its filter box would otherwise swallow the key)."""
    if imgui.is_key_pressed(imgui.Key.escape):
        imgui.close_current_popup()


def colour(rgb: tuple[float, float, float]) -> imgui.ImVec4:
    return imgui.ImVec4(rgb[0], rgb[1], rgb[2], 1.0)


def bone_picker(
    label: str, state: AppState, current: int, filter_text: str, help_text: str
) -> tuple[int | None, str]:
    """A searchable combo of bones (tree order, indented). Returns (picked or None, filter)."""
    skeleton = state.session.document.loaded.skeleton
    picked: int | None = None
    preview = f"{skeleton.bones[current].name}  #{current}"
    # A popup wider than the combo, so that deep bones keep a readable indentation.
    imgui.set_next_window_size_constraints(imgui.ImVec2(270.0 * state.view.ui_scale, 0.0),
                                           imgui.ImVec2(420.0 * state.view.ui_scale, 600.0))
    # The label on its own line and the combo across the column: long names (BVH
    # "mixamorig:RightForeArm") stay readable in narrow windows.
    imgui.text(label)
    imgui.set_next_item_width(-1)
    opened = imgui.begin_combo(f"##{label}", preview, imgui.ComboFlags_.height_large)
    tip(f"{preview}\n{help_text}")
    if not opened:
        return None, filter_text
    close_on_escape()
    if imgui.is_window_appearing():
        imgui.set_keyboard_focus_here()
        filter_text = ""
        state.ui.picker_scrolled = ""
    imgui.set_next_item_width(-1)
    _, filter_text = imgui.input_text_with_hint("##filter", "type to filter bones", filter_text)
    tip("Type part of a bone name; Enter picks the first match.")
    items = bone_items(skeleton, filter_text)
    if items and imgui.is_item_focused() and imgui.is_key_pressed(imgui.Key.enter):
        picked = items[0].index
    indent_px = 0.0 if filter_text else imgui.get_style().indent_spacing * 0.6
    chain_bones = set(state.session.document.chain.bone_indices)
    # The list scrolls in its own child window, so the filter box stays in view.
    rows = min(max(len(items), 1), 16)
    imgui.begin_child("##bones", imgui.ImVec2(0.0, rows * imgui.get_text_line_height_with_spacing()
                                              + imgui.get_style().window_padding.y))
    for item in items:
        imgui.push_id(item.index)
        if item.depth and indent_px:
            imgui.indent(item.depth * indent_px)
        if item.index in chain_bones:
            imgui.push_style_color(imgui.Col_.text, colour(state.view.display.chain_colour))
        clicked, _ = imgui.selectable(item.label, item.index == current)
        if item.index in chain_bones:
            imgui.pop_style_color()
        if item.index == current and state.ui.picker_scrolled != label and (
            imgui.get_scroll_max_y() > 0.0
        ):
            # Once the popup knows its size (not on its first frame), show the current bone.
            imgui.set_scroll_here_y()
            state.ui.picker_scrolled = label
        if item.depth and indent_px:
            imgui.unindent(item.depth * indent_px)
        imgui.pop_id()
        if clicked:
            picked = item.index
    if not items:
        imgui.text_disabled("no bone matches")
    imgui.end_child()
    if picked is not None:
        imgui.close_current_popup()
    imgui.end_combo()
    return picked, filter_text


def side_window(title: str, left: bool, state: AppState) -> bool:
    width, height = state.view.viewport_px
    panel_width = actions.panel_width_px(state, left)
    x = 0.0 if left else float(width)
    imgui.set_next_window_pos(imgui.ImVec2(x, 0.0), imgui.Cond_.always,
                              imgui.ImVec2(0.0 if left else 1.0, 0.0))
    # Height 0 = fit the content (less to draw than a full-height column; on Mesa's CPU
    # renderer every covered pixel costs), at most the window's height.
    imgui.set_next_window_size(imgui.ImVec2(panel_width, 0.0), imgui.Cond_.always)
    imgui.set_next_window_size_constraints(imgui.ImVec2(panel_width, 0.0),
                                           imgui.ImVec2(panel_width, float(height)))
    expanded, _ = imgui.begin(title, None, PANEL_FLAGS)
    if left:
        state.ui.left_panel_collapsed = not expanded
    else:
        state.ui.right_panel_collapsed = not expanded
    if expanded:
        imgui.push_item_width(imgui.get_content_region_avail().x * (1.0 - LABEL_WIDTH))
    return expanded


def end_side_window(expanded: bool) -> None:
    if expanded:
        imgui.pop_item_width()
    imgui.end()
