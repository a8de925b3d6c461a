"""The edit saved with a clip (``NAME.ikedit.json``, `ikviewer.edit.sidecar`): offered when a
clip with one beside it is opened, loaded as one undo step."""

from __future__ import annotations

from pathlib import Path

from ikviewer.errors import IKViewerError
from ikviewer.viewer.state import AppState


def offer_saved_edit(state: AppState) -> None:
    """After a clip is opened: remember the edit saved beside it (if any, and readable) for
    the prompt; an unreadable one is said and not offered."""
    from ikviewer.edit.sidecar import find_saved_edit, read_saved_edit

    state.ui.saved_edit_offer = None
    loaded = state.session.document.loaded
    if state.session.clip_edit is None:
        return
    path = find_saved_edit(loaded.motion_path or loaded.path)
    if path is None:
        return
    try:
        state.ui.saved_edit_offer = read_saved_edit(path)
    except IKViewerError as error:
        state.ui.error_message = f"the edit saved beside the clip cannot be read: {error}"


def _opened_files(state: AppState) -> tuple[Path, ...]:
    loaded = state.session.document.loaded
    return tuple(Path(p).resolve() for p in (loaded.path, loaded.motion_path) if p is not None)


def answer_saved_edit(state: AppState, load: bool) -> bool:
    """The prompt's answer. Loading opens the files the edit was made on (when the sidecar
    names them and they exist) with the edit, and proposes to save back to the clip it was
    saved with; else the edit applies to the opened clip. One undo step; False (the reason
    shown) when it does not fit."""
    from ikviewer.edit.session import replace_all
    from ikviewer.viewer.actions.clip import _clip_do
    from ikviewer.viewer.actions.files import open_file

    saved = state.ui.saved_edit_offer
    state.ui.saved_edit_offer = None
    if saved is None or not load:
        return False
    loaded = state.session.document.loaded
    saved_clip = Path(loaded.motion_path or loaded.path)
    note = ""
    if saved.source_exists() and saved.source != _opened_files(state):
        motion = saved.source[1] if len(saved.source) > 1 else None
        if not open_file(state, saved.source[0], motion):
            return False
        state.ui.saved_edit_offer = None  # the source has none of its own to offer now
        note = (f"opened {Path(motion or saved.source[0]).name}, the clip {saved_clip.name} "
                f"was made from; Save clip writes {saved_clip.name} again")
        state.ui.file_ui.save_path = str(saved_clip)
    elif saved.source:
        note = (f"the files it was made on are not found ({saved.source[0].name}): it "
                f"applies on top of {saved_clip.name}")
    clip_edit = state.session.clip_edit
    if clip_edit is None:
        state.ui.error_message = "no clip to load the edit on"
        return False
    if not _clip_do(state, replace_all(clip_edit.edit, saved.edit), "load the saved edit"):
        state.ui.error_message = f"{saved.path.name}: {state.ui.error_message}"
        return False
    state.ui.info_message = f"loaded the edit ({saved.summary()})" + (
        f"; {note}" if note else "")
    return True
