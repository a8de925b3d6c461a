"""The prompt offering the edit saved with the opened clip (``NAME.ikedit.json``)."""

from __future__ import annotations

from imgui_bundle import imgui

from ikviewer.viewer import actions
from ikviewer.viewer.panels.widgets import tip
from ikviewer.viewer.requests import post
from ikviewer.viewer.state import AppState

SAVED_EDIT_POPUP = "Edit saved with this clip"


def saved_edit_text(saved: object, opened_name: str) -> str:
    """The prompt's sentence, e.g. "walk_edited.ikedit.json holds the edit this clip was
    saved with: 1 key, 4 plants, made on 07_05-walk.amc."."""
    source = getattr(saved, "source", ())
    made_on = f", made on {source[-1].name}" if source else ""
    return (f"{saved.path.name} holds the edit {opened_name} was saved with: "  # type: ignore[attr-defined]
            f"{saved.summary()}{made_on}.")  # type: ignore[attr-defined]


def draw_saved_edit_prompt(state: AppState) -> None:
    """Offer to load the saved edit (after the recovery prompt, if both apply)."""
    saved = state.ui.saved_edit_offer
    clip_edit = state.session.clip_edit
    if saved is None or (clip_edit is not None and clip_edit.recovered is not None):
        return
    if not imgui.is_popup_open(SAVED_EDIT_POPUP):
        imgui.open_popup(SAVED_EDIT_POPUP)
    opened, _ = imgui.begin_popup_modal(SAVED_EDIT_POPUP, None,
                                        imgui.WindowFlags_.always_auto_resize)
    if not opened:
        return
    loaded = state.session.document.loaded
    name = (loaded.motion_path or loaded.path).name
    imgui.text(saved_edit_text(saved, name))
    if saved.source_exists():
        imgui.text_disabled("Loading opens that file with the edit, to edit it again.")
    if imgui.button("Load the edit", imgui.ImVec2(140, 0)):
        post(state, actions.answer_saved_edit, True)
        imgui.close_current_popup()
    tip("Keys and plants come back as they were saved (one undo step); Save clip writes "
        f"{name} again.")
    imgui.same_line()
    if imgui.button("Not now", imgui.ImVec2(120, 0)) or imgui.is_key_pressed(imgui.Key.escape):
        post(state, actions.answer_saved_edit, False)
        imgui.close_current_popup()
    tip("Keep the clip as it is (the saved edit stays on disk).")
    imgui.end_popup()
