"""The File section: open, motion frame, save."""

from __future__ import annotations

from pathlib import Path

from imgui_bundle import imgui

from ikviewer.formats import Loaded
from ikviewer.formats.report import file_report
from ikviewer.viewer import actions
from ikviewer.viewer.document import length_unit_label
from ikviewer.viewer.filebrowser import start_browser
from ikviewer.viewer.panels.widgets import (
    AMBER,
    GREY,
    tip,
    traced,
)
from ikviewer.viewer.requests import post
from ikviewer.viewer.state import AppState


def draw_file_section(state: AppState) -> None:
    """Open ASF/AMC/BVH, pick the motion frame, save the edited pose."""
    loaded = state.session.document.loaded
    skeleton = loaded.skeleton
    imgui.text_wrapped(f"Skeleton: {Path(loaded.path).name} ({skeleton.n_bones} bones)")
    tip(str(loaded.path))
    imgui.push_text_wrap_pos(0.0)
    imgui.text_disabled(f"Lengths in {length_unit_label(skeleton)}")
    imgui.pop_text_wrap_pos()
    tip("Every distance, target and epsilon is in the file's own length unit; metres are "
         "shown where the file says how long a unit is (ASF :units length) or a BVH's "
         "height reads plainly as metres, centimetres or millimetres (as convert's glTF).")
    if skeleton.source_format == "bvh":
        _draw_bvh_positions(state, str(skeleton.metadata.get("bvh_positions", "add")))
    summary = motion_summary(loaded)
    if summary:
        imgui.text_wrapped(summary)
        if loaded.motion_path is not None:
            tip(str(loaded.motion_path))
    width = (imgui.get_content_region_avail().x - imgui.get_style().item_spacing.x) / 2.0
    if imgui.button("Open skeleton...", imgui.ImVec2(width, 0)):
        state.ui.file_ui.browser = start_browser("open", "Open a skeleton", (".asf", ".bvh"),
                                                 actions.browser_start(state, loaded.path))
    tip("Open an ASF or BVH file (or drop one on the window).")
    imgui.same_line()
    imgui.begin_disabled(skeleton.source_format != "asf")
    if imgui.button("Open motion...", imgui.ImVec2(width, 0)):
        state.ui.file_ui.browser = start_browser(
            "motion", "Open an AMC motion", (".amc",),
            actions.browser_start(state, loaded.motion_path or loaded.path))
    imgui.end_disabled()
    traced(state, "Open motion...")
    tip("Apply an AMC motion to the open ASF skeleton (or drop an .amc on the window).",)

    imgui.separator()
    kind = "BVH" if skeleton.source_format == "bvh" else "AMC"
    imgui.set_next_item_width(-imgui.get_frame_height() - imgui.get_style().item_spacing.x - 8)
    changed, state.ui.file_ui.save_path = imgui.input_text(
        "##savepath", state.ui.file_ui.save_path, imgui.InputTextFlags_.elide_left
    )
    if changed:
        state.ui.file_ui.confirm_overwrite = False
    tip(f"Where to save the edited pose ({kind}). The opened files are never overwritten.")
    imgui.same_line()
    if imgui.button("...##browse_save"):
        state.ui.file_ui.browser = start_browser(
            "save", f"Save the pose as {kind}", (f".{kind.lower()}",), state.ui.file_ui.save_path,
            save=True,
        )
    tip("Choose where to save.")
    half = (imgui.get_content_region_avail().x - imgui.get_style().item_spacing.x) / 2.0
    if imgui.button("Save clip", imgui.ImVec2(half, 0)):
        post(state, actions.save_clip, state.ui.file_ui.save_path)
    traced(state, "Save clip")
    tip(f"Write every frame of the edited clip as {kind} (the opened file's header and frame "
        "numbers; asks before replacing a file).")
    imgui.same_line()
    if imgui.button("Save pose", imgui.ImVec2(half, 0)):
        post(state, actions.save_pose, state.ui.file_ui.save_path)
    tip(f"Write the pose shown as a one-frame {kind} file (asks before replacing a file).")
    if actions.unsaved(state):
        imgui.text_colored(AMBER, "unsaved changes")
        tip("Some frames differ from the opened (or last saved) clip.")
    if state.ui.info_message:  # wrapped: a key's notes are long, never cut at the edge
        imgui.push_text_wrap_pos(0.0)
        imgui.text_colored(GREY, state.ui.info_message)
        imgui.pop_text_wrap_pos()
    imgui.push_style_color(imgui.Col_.text, imgui.get_style().color_(imgui.Col_.text_disabled))
    imgui.text_wrapped("Drop .asf, .amc or .bvh files on the window to open them.")
    imgui.pop_style_color()
    if imgui.tree_node("What was read"):
        for line in file_facts(loaded):
            imgui.text_wrapped(line)
        imgui.tree_pop()
    tip("What ikviewer made of the file, as `ikviewer info` prints it: End Site names, frame "
        "rate, BVH position convention and why, up axis, height, bone names and roles, what "
        "was assumed.")


def draw_overwrite_popup(state: AppState) -> None:
    """"Replace file?": drawn at the top level, so that it shows whichever section is open
    (the File section's Save, or the "unsaved changes" prompt's Save clip)."""
    if state.ui.file_ui.confirm_overwrite and not imgui.is_popup_open("Replace file?"):
        imgui.open_popup("Replace file?")
    opened, _ = imgui.begin_popup_modal("Replace file?", None,
                                        imgui.WindowFlags_.always_auto_resize)
    if not opened:
        return
    imgui.text(replace_question(state.ui.file_ui.save_path, state.ui.file_ui.confirm_clip))
    if imgui.button("Replace", imgui.ImVec2(120, 0)):
        post(state, actions.answer_overwrite, True)
        imgui.close_current_popup()
    traced(state, "replace: Replace")
    tip("Overwrite the existing file.")
    imgui.same_line()
    if imgui.button("Cancel", imgui.ImVec2(120, 0)) or imgui.is_key_pressed(imgui.Key.escape):
        post(state, actions.answer_overwrite, False)
        imgui.close_current_popup()
    tip("Keep the existing file.")
    imgui.end_popup()


def replace_question(path: str, clip: bool) -> str:
    """What "Replace file?" asks: the file, and for a clip the edit saved beside it when that
    exists too (both are replaced)."""
    from pathlib import Path

    from ikviewer.edit.sidecar import sidecar_path

    target = Path(path).expanduser()
    sidecar = sidecar_path(target) if clip else None
    if sidecar is not None and sidecar.exists():
        what = f"{path}\nand its edit {sidecar.name} already exist" if target.exists() else (
            f"{sidecar}\n(the edit saved with {target.name}) already exists")
        return what + ". Replace them?" if target.exists() else what + ". Replace it?"
    return f"{path}\nalready exists. Replace it?"


def frames_text(count: int) -> str:
    """"1 frame", "517 frames"."""
    return f"{count} frame" + ("" if count == 1 else "s")


def file_facts(loaded: Loaded) -> list[str]:
    """The lines of ``ikviewer info`` for the opened file (worked out once per opened file)."""
    return loaded.skeleton.cached(f"file_report:{id(loaded.motion)}",
                                  lambda: file_report(loaded).lines())


def motion_summary(loaded: object) -> str:
    """The File section's motion line ("Motion: 02_01.amc (1 frame)"), or "" without one."""
    motion = getattr(loaded, "motion", None)
    if motion is None or not motion.n_frames:
        return ""
    motion_path = getattr(loaded, "motion_path", None)
    if motion_path is not None:
        return f"Motion: {Path(motion_path).name} ({frames_text(motion.n_frames)})"
    return f"Motion: {frames_text(motion.n_frames)} in the BVH"


def _draw_bvh_positions(state: AppState, current: str) -> None:
    """The BVH position convention used, with a way to open the file with the other."""
    imgui.text("Positions")
    imgui.same_line()
    for mode, help_text in (
        ("add", "A joint's translation is OFFSET + its position channels (three.js, the "
                "Biovision papers)."),
        ("replace", "A joint with position channels is placed by them alone (Blender)."),
    ):
        if imgui.radio_button(mode, current == mode) and mode != current:
            post(state, actions.guarded, actions.reopen_bvh, mode)
        tip(f"{help_text} Chosen from the file itself when it opens; click to open it again "
            "this way.")
        imgui.same_line()
    imgui.new_line()
