"""Files: the state on a document, opening, saving poses and clips, the unsaved prompt."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ikviewer.edit.clock import PlaybackClock
from ikviewer.edit.data import Edit
from ikviewer.edit.sidecar import save_clip_with_edit, sidecar_path
from ikviewer.errors import IKViewerError, TruncatedFileError
from ikviewer.ik import GoalParams
from ikviewer.model import Motion
from ikviewer.resources import resource_dir
from ikviewer.viewer.actions.clip import open_clip_edit
from ikviewer.viewer.actions.framing import frame_scene
from ikviewer.viewer.actions.settings import chain_names, limits_warning, set_iterations_per_frame
from ikviewer.viewer.actions.solve import _rebuild, _refresh_fk
from ikviewer.viewer.document import Document
from ikviewer.viewer.session import ViewerSession
from ikviewer.viewer.state import AppState
from ikviewer.viewer.ui import TruncatedOffer
from ikviewer.viewer.view import ViewState

if TYPE_CHECKING:
    from ikviewer.viewer.camera import OrbitCamera
    from ikviewer.viewer.scene import DisplayOptions


def create_state(
    document: Document,
    params: GoalParams,
    camera: OrbitCamera,
    display: DisplayOptions,
    iterations_per_frame: int | None = None,
) -> AppState:
    """A fresh `AppState` on `document` with the Stepper for its chain, FK done, camera
    framed."""
    session = ViewerSession(document=document, params=params, clock=_clock(document))
    state = AppState(session=session, view=ViewState(camera=camera, display=display))
    if iterations_per_frame is not None:
        set_iterations_per_frame(state, iterations_per_frame)
    state.ui.file_ui.save_path = default_save_path(document)
    _rebuild(state)
    _refresh_fk(state)
    if state.session.status.distance <= float(params.epsilon):
        state.session.status.state, state.session.status.settled = "converged", True
    open_clip_edit(state)
    frame_scene(state)
    return state


def _clock(document: Document) -> PlaybackClock:
    clip = document.clip
    clock = PlaybackClock(clip.n_frames, clip.frame_time_s)
    clock.seek(document.row)
    return clock


def default_save_path(document: Document) -> str:
    """Where "Save" proposes to write: ``<stem>_edited.amc|bvh`` beside the opened file.

    The built-in skeleton lives inside the installed package, which is no place for a user's
    work, so its edits are proposed in the current folder instead.
    """
    loaded = document.loaded
    extension = ".bvh" if loaded.skeleton.source_format == "bvh" else ".amc"
    source = Path(loaded.motion_path or loaded.path)
    folder = Path.cwd() if source.resolve().parent == resource_dir("assets").resolve() \
        else source.parent
    return str(folder / edited_name(source.stem, extension))


def edited_name(stem: str, extension: str) -> str:
    """``<stem>_edited<extension>``, without snowballing: an opened ``walk_edited`` (or
    ``walk_edited2``) proposes ``walk_edited2`` (``walk_edited3``), not ``walk_edited_edited``."""
    match = re.fullmatch(r"(.*)_edited(\d*)", stem)
    if match is None:
        return f"{stem}_edited{extension}"
    number = int(match.group(2) or 1) + 1
    return f"{match.group(1)}_edited{number}{extension}"


def browser_start(state: AppState, current: str | Path | None) -> Path:
    """Where the file chooser opens: the folder a file was last chosen in, else beside
    `current` (the open file), except for the built-in skeleton, which lives inside the
    installed package: then the current folder."""
    last = state.ui.file_ui.last_folder
    if last and Path(last).is_dir():
        return Path(last)
    if current is None:
        return Path.cwd()
    current = Path(current)
    if current.resolve().parent == resource_dir("assets").resolve():
        return Path.cwd()
    return current


def check_save_path(path: str | Path, extension: str) -> str:
    """'' when `path` is a usable file name ending in `extension` (".amc" / ".bvh", any case),
    else the reason, e.g. "x.amcfr : the name must end in .amc (no spaces around it)"."""
    text = str(path)
    name = Path(text).name
    if not text.strip() or not name:
        return "type a file name to save to"
    if text != text.strip():
        return f"{text!r}: the name has spaces around it"
    if Path(text).suffix.lower() != extension or name.lower() == extension:
        return f"{text}: the name must end in {extension}"
    return ""


def _replace_document(state: AppState, document: Document) -> None:
    state.session.document = document
    state.session.clip_edit = None
    state.session.undo.clear()
    state.session.goals, state.session.fixed, state.session.stepper = (), frozenset(), None
    state.session.stiffness = {}
    state.session.masses = {}  # (a --goals file's, for its skeleton: the length rule again)
    state.session.root_mode = "auto"
    state.session.posture_reference = "start"
    state.session.saved_values = None
    state.session.clock = _clock(document)
    state.ui.error_message = ""
    state.session.history.clear()
    state.ui.file_ui.save_path = default_save_path(document)
    state.ui.file_ui.confirm_overwrite = False
    state.ui.hover = None
    state.ui.hover_cache = None
    state.ui.drag = None
    _rebuild(state)
    _refresh_fk(state)
    open_clip_edit(state)
    frame_scene(state)


def open_file(state: AppState, path: str | Path, motion: str | Path | None = None,
              bvh_positions: str = "auto") -> bool:
    """Open a skeleton (ASF, optionally with an AMC, or BVH) in place of the current one;
    `bvh_positions` ("add", "replace", "auto") for a BVH's position channels.

    On failure the current skeleton stays and the error ("path:line: message") is shown.
    """
    document = _open_document(state, path, file=path, motion=motion,
                              bvh_positions=bvh_positions)
    if document is None:
        return False
    _replace_document(state, document)
    also = f" + {Path(motion).name}" if motion else ""
    state.ui.info_message = f"opened {Path(path).name}{also}"
    warning = limits_warning(document)
    if warning:
        state.ui.info_message += f"; {warning}"
    return True


def _open_document(state: AppState, shown: str | Path, **open_args: object) -> Document | None:
    """`Document.open(**open_args)`, or None with the error shown. A motion cut short with
    complete frames before the cut is offered instead (`UiState.truncated`: the window asks
    "open its N complete frames?")."""
    try:
        return Document.open(**open_args)  # type: ignore[arg-type]
    except TruncatedFileError as error:
        frames = _complete_frames(error)
        if frames:
            state.ui.truncated = TruncatedOffer(dict(open_args), frames, str(error))
            state.ui.error_message = ""
        else:
            state.ui.error_message = str(error)
    except IKViewerError as error:
        state.ui.error_message = str(error)
    except OSError as error:  # a reader that let one through: never crash the viewer
        state.ui.error_message = f"{shown}: {error}"
    return None


def _complete_frames(error: TruncatedFileError) -> int:
    """How many complete frames a file cut short holds (AMC: a `Motion`; BVH: a file)."""
    partial = error.partial
    motion = getattr(partial, "motion", partial)
    return int(getattr(motion, "n_frames", 0) or 0)


def answer_truncated(state: AppState, accept: bool) -> bool:
    """The "cut short" prompt: open the complete frames of the file (True) or not. True when
    they opened; the File section then says which frames were kept."""
    offer, state.ui.truncated = state.ui.truncated, None
    if offer is None or not accept:
        return False
    try:
        document = Document.open(**offer.open_args, keep_complete_frames=True)
    except (IKViewerError, OSError) as error:
        state.ui.error_message = str(error)
        return False
    _replace_document(state, document)
    state.ui.info_message = (f"opened the {document.clip.n_frames} complete frames of "
                             f"{Path(document.loaded.motion_path or document.loaded.path).name}"
                             " (the file is cut short)")
    return True


def apply_motion(state: AppState, motion_path: str | Path) -> bool:
    """Apply an AMC to the current ASF skeleton, keeping the chain (first frame shown)."""
    loaded = state.session.document.loaded
    if loaded.skeleton.source_format != "asf":
        state.ui.error_message = f"{motion_path}: an AMC motion needs an ASF skeleton open first"
        return False
    start, end = chain_names(state)
    document = _open_document(state, motion_path, file=loaded.path, motion=motion_path,
                              start=start, end=end)
    if document is None:
        return False
    # The new document's ball is beside the hand of the motion's first frame: the old one
    # was placed for another pose (often far away: CMU motions start anywhere in the room).
    _replace_document(state, document)
    state.ui.info_message = f"applied motion {Path(motion_path).name}"
    return True


def open_dropped(state: AppState, paths: list[str]) -> None:
    """Files dropped on the window: skeletons open, an .amc applies to the open ASF.

    An ASF and an AMC dropped together open as one; extra files are ignored.
    """
    by_kind: dict[str, str] = {}
    for raw in paths:
        suffix = Path(raw).suffix.lower()
        kind = {".asf": "skeleton", ".bvh": "skeleton", ".amc": "motion"}.get(suffix)
        if kind is None:
            state.ui.error_message = f"{raw}: not an .asf, .amc or .bvh file"
            continue
        by_kind.setdefault(kind, raw)
    if "skeleton" in by_kind:
        motion = by_kind.get("motion") if by_kind["skeleton"].lower().endswith(".asf") else None
        open_file(state, by_kind["skeleton"], motion)
    elif "motion" in by_kind:
        apply_motion(state, by_kind["motion"])


def _save_destination(state: AppState, path: str | Path, overwrite: bool,
                      clip: bool) -> tuple[Path, tuple[Path, ...]] | None:
    """The checks `save_pose` and `save_clip` share: the name's extension, never an opened
    file, and an existing file only when confirmed (else the panel is asked to confirm).

    Returns:
        (target path, opened files to protect), or None (error or confirmation shown).
    """
    loaded = state.session.document.loaded
    extension = ".bvh" if loaded.skeleton.source_format == "bvh" else ".amc"
    if clip and Path(str(path)).suffix.lower() in (".glb", ".gltf"):  # glTF export of the clip
        extension = Path(str(path)).suffix.lower()
    problem = check_save_path(path, extension)
    if problem:
        state.ui.error_message = problem
        return None
    target = Path(path).expanduser()
    protect = tuple(p for p in (loaded.path, loaded.motion_path) if p is not None)
    if any(Path(p).resolve() == target.resolve() for p in protect):
        state.ui.error_message = f"{target}: refusing to overwrite the opened file"
        return None
    if (target.exists() or (clip and sidecar_path(target).exists())) and not overwrite:
        state.ui.file_ui.confirm_overwrite = True
        state.ui.file_ui.confirm_clip = clip
        return None
    state.ui.file_ui.confirm_overwrite = False
    return target, protect


def save_pose(state: AppState, path: str | Path, overwrite: bool = False) -> bool:
    """Save the edited pose: AMC for ASF skeletons, BVH for BVH skeletons (one frame).

    Never overwrites the opened files. An existing file is only replaced with
    `overwrite=True`; otherwise `file_ui.confirm_overwrite` is set for the panel to ask.
    """
    document = state.session.document
    loaded = document.loaded
    checked = _save_destination(state, path, overwrite, clip=False)
    if checked is None:
        return False
    target, protect = checked
    skeleton = loaded.skeleton
    frame_number = document.frame if document.frame is not None else 1
    frame_time = loaded.motion.frame_time_s if loaded.motion is not None else 1.0 / 120.0
    motion = Motion(skeleton, document.values[None, :].copy(), np.array([frame_number]),
                    frame_time)
    try:
        if skeleton.source_format == "bvh":
            from ikviewer.formats.bvh import write_bvh

            write_bvh(target, motion, protect=protect)
        else:
            from ikviewer.formats.amc import write_amc

            write_amc(target, motion, protect=protect)
    except IKViewerError as error:
        state.ui.error_message = str(error)
        return False
    except OSError as error:
        state.ui.error_message = f"{target}: {error.strerror or error}"
        return False
    state.ui.error_message = ""
    state.ui.info_message = f"saved {target}"
    return True


def save_clip(state: AppState, path: str | Path, overwrite: bool = False) -> bool:
    """Save the whole edited clip (every frame; AMC with the opened header and frame numbers,
    or BVH), with the same checks and confirmation as `save_pose`. Clears "unsaved"."""
    from ikviewer.viewer.actions.keying import finish

    finish(state)  # a key still being solved is part of what is saved
    document = state.session.document
    checked = _save_destination(state, path, overwrite, clip=True)
    if checked is None:
        return False
    target, protect = checked
    document.store()
    clip_edit = state.session.clip_edit
    try:
        _, sidecar = save_clip_with_edit(document.clip, clip_edit.edit if clip_edit else Edit(),
                                         target, protect=protect)
    except IKViewerError as error:
        state.ui.error_message = str(error)
        return False
    state.session.saved_values = document.clip.values.copy()
    _saved_clip_edit(state)
    state.ui.error_message = ""
    state.ui.info_message = f"saved {document.clip.n_frames} frames to {target}" + (
        f" and its edit to {sidecar.name}" if sidecar is not None else "")
    return True


def _saved_clip_edit(state: AppState) -> None:
    """The whole clip is saved: its recovery file goes (it would offer again, on the next
    opening, an edit that is already in the saved file) and the clip edit is clean."""
    clip_edit = state.session.clip_edit
    if clip_edit is None:
        return
    clip_edit.dirty = False
    clip_edit.recovered = None
    if clip_edit.recovery is not None:
        clip_edit.recovery.discard()


def unsaved(state: AppState) -> bool:
    """True when the clip differs from what was opened or last saved."""
    clip = state.session.document.clip
    saved = state.session.saved_values
    reference = clip.original if saved is None or saved.shape != clip.values.shape else saved
    return bool(np.any(clip.values != reference))


def guarded(state: AppState, action: Callable[..., object], *args: object) -> None:
    """Run `action(state, *args)` (open another file, quit) now, or, with unsaved changes,
    after the user answers the "unsaved changes" prompt."""
    from ikviewer.viewer.actions.keying import finish

    finish(state)  # a key still being solved counts as a change
    if unsaved(state):
        state.ui.pending = (action, args)
    else:
        action(state, *args)


def request_quit(state: AppState) -> None:
    """Ctrl+Q or the window's close button: quit, asking first about unsaved changes."""
    guarded(state, _quit)


def _quit(state: AppState) -> None:
    state.ui.quit_requested = True


def answer_pending(state: AppState, answer: str) -> None:
    """The prompt's answer: "save" (the clip, then go on), "discard" (go on) or "cancel"."""
    pending = state.ui.pending
    state.ui.pending = None
    if pending is None or answer == "cancel":
        return
    if answer == "save" and not save_clip(state, state.ui.file_ui.save_path):
        # An existing file is replaced only after the same "Replace file?" confirmation as
        # the File section's Save clip; the quit (or open) waits for it. Else the error
        # shows and nothing happens: nothing is lost.
        if state.ui.file_ui.confirm_overwrite:
            state.ui.file_ui.after_save = pending
        return
    action, args = pending
    action(state, *args)


def answer_overwrite(state: AppState, replace: bool) -> bool:
    """The "Replace file?" answer: write the waiting save over the existing file (then run
    what waited for it, e.g. the quit), or keep the file and stay. True when written."""
    file_ui = state.ui.file_ui
    after, file_ui.after_save = file_ui.after_save, None
    file_ui.confirm_overwrite = False
    if not replace:
        return False
    save = save_clip if file_ui.confirm_clip else save_pose
    if not save(state, file_ui.save_path, overwrite=True):
        return False
    if after is not None:
        action, args = after
        action(state, *args)
    return True


def reopen_bvh(state: AppState, positions: str) -> bool:
    """Open the current BVH again with the other position convention ("add" / "replace")."""
    loaded = state.session.document.loaded
    if loaded.skeleton.source_format != "bvh":
        return False
    return open_file(state, loaded.path, bvh_positions=positions)
