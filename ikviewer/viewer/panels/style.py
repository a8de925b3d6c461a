"""The ImGui style of the viewer (applied once when the window opens)."""

from __future__ import annotations

from imgui_bundle import imgui

GRAB_MIN_SIZE_PX = 5.0  # a thin slider grab: the value printed on the slider stays readable
GRAB_ALPHA = 0.45


def apply_style(style: imgui.Style, content_scale: float = 1.0) -> None:
    """Dark theme, rounded frames, slightly translucent panels, opaque popups, thin and
    translucent slider grabs (wide opaque grabs covered the slider's value); scaled for HiDPI."""
    imgui.style_colors_dark(style)
    style.window_rounding = 4.0
    style.frame_rounding = 3.0
    style.grab_rounding = 3.0
    style.window_border_size = 0.0
    style.frame_padding = imgui.ImVec2(6.0, 4.0)
    style.item_spacing = imgui.ImVec2(8.0, 6.0)
    style.grab_min_size = GRAB_MIN_SIZE_PX
    bg = style.color_(imgui.Col_.window_bg)
    style.set_color_(imgui.Col_.window_bg, imgui.ImVec4(bg.x, bg.y, bg.z, 0.92))
    # Opaque popups: the bone list would otherwise show the panel's text through it.
    popup = style.color_(imgui.Col_.popup_bg)
    style.set_color_(imgui.Col_.popup_bg, imgui.ImVec4(popup.x, popup.y, popup.z, 1.0))
    for colour in (imgui.Col_.slider_grab, imgui.Col_.slider_grab_active):
        grab = style.color_(colour)
        style.set_color_(colour, imgui.ImVec4(grab.x, grab.y, grab.z, GRAB_ALPHA))
    if content_scale != 1.0:
        style.scale_all_sizes(content_scale)
