"""Tests of viewer/actions/files.py: saving never replaces a file unasked (the quit prompt
too), and a saved clip leaves no recovery behind."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_actions import make_state

from ikviewer.model import Motion
from ikviewer.resources import default_skeleton_path
from ikviewer.viewer import actions
from ikviewer.viewer import input as viewer_input
from ikviewer.viewer.document import Document


def five_frame_document(tmp_path: Path) -> Document:
    """The built-in skeleton with a 5-frame AMC written to `tmp_path` (frames 1..5)."""
    from ikviewer.formats.amc import write_amc

    skeleton = Document.open().skeleton
    frames = np.zeros((5, skeleton.n_dofs))
    frames[:, skeleton.dof_slice(skeleton.index("rhumerus"))] = np.arange(5)[:, None] * 0.1
    amc = tmp_path / "five.amc"
    write_amc(amc, Motion(skeleton, frames, np.arange(1, 6), 1.0 / 120.0))
    return Document.open(default_skeleton_path(), motion=amc)


def _edit_a_frame(state) -> None:
    actions.set_target(state, state.session.status.end_world + np.array([1.0, -1.0, 1.0]))
    for _ in range(10):
        actions.run_ik_frame(state)
    assert actions.unsaved(state)


def _ctrl_q(state) -> None:
    viewer_input.on_key(state, viewer_input.KEY_Q, True, False, mods=viewer_input.MOD_CONTROL)


def test_quit_prompt_save_asks_before_replacing_an_existing_file(tmp_path: Path) -> None:
    """Ctrl+Q, "Save clip" onto an earlier saved edit: nothing is written and the viewer
    stays until "Replace file?" is answered; Cancel keeps the file and stays, Replace
    writes the clip and then quits."""
    state = make_state(five_frame_document(tmp_path))
    earlier = tmp_path / "five_edited.amc"
    earlier.write_text("an earlier saved edit\n")
    state.ui.file_ui.save_path = str(earlier)
    _edit_a_frame(state)
    _ctrl_q(state)
    actions.answer_pending(state, "save")
    assert earlier.read_text() == "an earlier saved edit\n"
    assert state.ui.file_ui.confirm_overwrite and not state.ui.quit_requested
    assert not actions.answer_overwrite(state, False)
    assert earlier.read_text() == "an earlier saved edit\n"
    assert not state.ui.quit_requested and actions.unsaved(state)
    _ctrl_q(state)
    actions.answer_pending(state, "save")
    assert actions.answer_overwrite(state, True)
    assert earlier.read_text().startswith("# AMC")
    assert state.ui.quit_requested and not actions.unsaved(state)


def test_quit_prompt_save_to_a_new_file_saves_and_quits(tmp_path: Path) -> None:
    """No file at the save path: "Save clip" in the quit prompt writes it and quits at once."""
    state = make_state(five_frame_document(tmp_path))
    out = tmp_path / "new.amc"
    state.ui.file_ui.save_path = str(out)
    _edit_a_frame(state)
    _ctrl_q(state)
    actions.answer_pending(state, "save")
    assert out.read_text().startswith("# AMC") and state.ui.quit_requested


def test_quit_prompt_never_writes_over_the_opened_files(tmp_path: Path) -> None:
    """The save path set to the opened AMC: the quit prompt's Save refuses (error shown),
    the file is untouched and the viewer stays."""
    document = five_frame_document(tmp_path)
    state = make_state(document)
    amc = Path(document.loaded.motion_path)
    before = amc.read_bytes()
    state.ui.file_ui.save_path = str(amc)
    _edit_a_frame(state)
    _ctrl_q(state)
    actions.answer_pending(state, "save")
    assert amc.read_bytes() == before
    assert "opened file" in state.ui.error_message and not state.ui.quit_requested


def test_saving_the_whole_clip_removes_the_recovery_file(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """A plant leaves a recovery file; Save clip removes it, and opening the same files
    again offers no recovery."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    document = five_frame_document(tmp_path)
    state = make_state(document)
    assert actions.add_plant_here(state, "rhand")
    recovery = state.session.clip_edit.recovery.path
    assert recovery.is_file()
    assert actions.save_clip(state, tmp_path / "saved.amc"), state.ui.error_message
    assert not recovery.exists()
    again = make_state(Document.open(document.loaded.path, motion=document.loaded.motion_path))
    assert again.session.clip_edit.recovered is None


def test_the_quit_prompt_then_the_replace_popup_with_real_clicks(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """Through the panels (real ImGui clicks): the quit prompt's Save clip opens "Replace
    file?" (even with the File section closed); its Cancel keeps the file, its Replace
    writes the clip and quits."""
    pytest.importorskip("imgui_bundle")
    from test_panels import HeadlessUi

    ui = HeadlessUi(monkeypatch, (1280, 720))
    try:
        state = make_state(five_frame_document(tmp_path))
        earlier = tmp_path / "five_edited.amc"
        earlier.write_text("an earlier saved edit\n")
        state.ui.file_ui.save_path = str(earlier)
        _edit_a_frame(state)
        _ctrl_q(state)
        ui.click(state, "Save clip")  # the prompt's (drawn after the File section's)
        ui.frame(state, 2)
        assert "Replace" in ui.rects and earlier.read_text() == "an earlier saved edit\n"
        ui.click(state, "Cancel")
        assert earlier.read_text() == "an earlier saved edit\n"
        assert not state.ui.quit_requested and not state.ui.file_ui.confirm_overwrite
        _ctrl_q(state)
        ui.click(state, "Save clip")
        ui.click(state, "Replace")
        assert earlier.read_text().startswith("# AMC") and state.ui.quit_requested
    finally:
        ui.close()


def _cut_amc(tmp_path: Path, frames: int = 20, keep: int = 12) -> tuple[Path, np.ndarray]:
    """An AMC of `frames` frames on the built-in skeleton cut in the middle of frame
    `keep` + 1 (as a copy interrupted); returns it and the frames written."""
    from ikviewer.formats.amc import write_amc

    skeleton = Document.open().skeleton
    values = np.zeros((frames, skeleton.n_dofs))
    values[:, skeleton.dof_slice(skeleton.index("rhumerus"))] = np.linspace(0, 1, frames)[:, None]
    amc = tmp_path / "whole.amc"
    write_amc(amc, Motion(skeleton, values, np.arange(1, frames + 1), 1.0 / 120.0))
    lines = amc.read_text().splitlines(keepends=True)
    start = next(i for i, line in enumerate(lines) if line.strip() == str(keep + 1))
    cut = tmp_path / "cut.amc"
    cut.write_text("".join(lines[:start + 3]) + lines[start + 3][:4])
    return cut, values


def test_a_cut_amc_offers_its_complete_frames_with_the_count(monkeypatch: pytest.MonkeyPatch,
                                                             tmp_path: Path) -> None:
    """Opening a cut AMC (real ImGui clicks): no error, the prompt offers "Open 12 complete
    frames"; it opens them (the values of the frames before the cut) and the file stays as
    it was; Cancel keeps the open file."""
    pytest.importorskip("imgui_bundle")
    from test_panels import HeadlessUi

    cut, values = _cut_amc(tmp_path)
    before = cut.read_bytes()
    ui = HeadlessUi(monkeypatch, (1280, 720))
    try:
        state = make_state()
        assert not actions.open_file(state, default_skeleton_path(), cut)
        assert state.ui.truncated is not None and state.ui.truncated.frames == 12
        assert state.ui.error_message == ""
        ui.click(state, "Cancel##truncated")
        assert state.ui.truncated is None and state.session.document.loaded.motion_path != cut
        actions.open_dropped(state, [str(default_skeleton_path()), str(cut)])
        ui.click(state, "Open 12 complete frames")
        clip = state.session.document.clip
        assert clip.n_frames == 12 and state.session.document.loaded.motion_path == cut
        np.testing.assert_allclose(clip.original, values[:12], atol=1e-5)
        assert "12 complete frames" in state.ui.info_message
        assert cut.read_bytes() == before
        assert actions.default_save_path(state.session.document) != str(cut)
    finally:
        ui.close()


def test_a_cut_amc_applied_to_the_open_skeleton_is_offered_too(tmp_path: Path) -> None:
    """"Open motion..." of a cut AMC on the open ASF: the same offer; accepted, the chain
    stays."""
    cut, _ = _cut_amc(tmp_path)
    state = make_state()
    assert actions.set_end_bone(state, "rradius")
    assert not actions.apply_motion(state, cut)
    assert state.ui.truncated.frames == 12
    assert actions.answer_truncated(state, True)
    assert state.session.document.clip.n_frames == 12
    assert actions.chain_names(state)[1] == "rradius"


@pytest.mark.parametrize(("stem", "expected"), [
    ("07_05-walk", "07_05-walk_edited.amc"), ("07_05-walk_edited", "07_05-walk_edited2.amc"),
    ("walk_edited2", "walk_edited3.amc"), ("walk_edited_x", "walk_edited_x_edited.amc")])
def test_save_names_do_not_snowball(stem: str, expected: str) -> None:
    """An opened "<stem>_edited" proposes "<stem>_edited2", never "_edited_edited"."""
    assert actions.edited_name(stem, ".amc") == expected


def test_a_reopened_edit_proposes_the_next_name(tmp_path: Path) -> None:
    """Open five_edited.amc: Save proposes five_edited2.amc beside it."""
    document = five_frame_document(tmp_path)
    edited = tmp_path / "five_edited.amc"
    edited.write_bytes(Path(document.loaded.motion_path).read_bytes())
    state = make_state(Document.open(default_skeleton_path(), motion=edited))
    assert state.ui.file_ui.save_path == str(tmp_path / "five_edited2.amc")


def test_tiny_errors_show_as_zero() -> None:
    """An error below a thousandth of epsilon reads "0 units"; one above it keeps its value."""
    pytest.importorskip("imgui_bundle")
    from ikviewer.viewer.panels.widgets import format_length

    skeleton = Document.open().skeleton
    assert format_length(5.958e-15, skeleton, 1e-3) == "0 units"
    assert format_length(2e-6, skeleton, 1e-3).startswith("2e-06 units")
    assert format_length(5.958e-15, skeleton).startswith("5.958e-15 units")


def test_ctrl_s_saves_the_clip_and_asks_before_replacing(tmp_path: Path) -> None:
    """Ctrl+S writes the whole clip to the save path; a second Ctrl+S onto the now existing
    file asks ("Replace file?") instead of writing."""
    state = make_state(five_frame_document(tmp_path))
    out = tmp_path / "keys.amc"
    state.ui.file_ui.save_path = str(out)
    _edit_a_frame(state)
    viewer_input.on_key(state, viewer_input.KEY_S, True, False, mods=viewer_input.MOD_CONTROL)
    assert out.read_text().startswith("# AMC") and not actions.unsaved(state)
    written = out.read_bytes()
    _edit_a_frame(state)
    viewer_input.on_key(state, viewer_input.KEY_S, True, False, mods=viewer_input.MOD_CONTROL)
    assert state.ui.file_ui.confirm_overwrite and out.read_bytes() == written


def test_a_bvh_whose_height_reads_as_metres_or_centimetres_shows_metres_too() -> None:
    """The viewer's lengths (Status, Goals, Plants, the key notes, File's "Lengths in") give
    metres for a BVH where its height reads plainly as m/cm/mm, by the rule convert's glTF
    uses, on the opened motion (a Bandai-Namco walk's rest pose alone says nothing: its
    OFFSETs are zero); inches and CMU BVH units (too close to tell) stay in units. They
    were in units alone for every BVH."""
    from conftest import MOCAP_DIR, WILD_DIR, WILD_IN_REPO

    from ikviewer.viewer.document import length_unit_label
    from ikviewer.viewer.panels.widgets import format_length

    games = Document.open(WILD_IN_REPO / "games105_walk60.bvh")
    assert format_length(0.05, games.skeleton) == "0.05 units (5 cm)"
    assert length_unit_label(games.skeleton) == "file units (1 unit = 1 m, from its height)"
    from ikviewer.viewer.lengths import metres_per_unit

    assert metres_per_unit(games.skeleton) == 1.0
    pose = Document.open(WILD_IN_REPO / "opencollar_bend_1.bvh")
    assert metres_per_unit(pose.skeleton) is None  # inches: a guess info states, not shown
    assert format_length(2.0, pose.skeleton) == "2 units"
    assert length_unit_label(pose.skeleton) == "file units"
    if (MOCAP_DIR / "07-walk.asf").is_file():
        cmu = Document.open(MOCAP_DIR / "07-walk.asf")
        assert length_unit_label(cmu.skeleton) == "file units (1 unit = 0.05644 m)"
    walk = WILD_DIR / "bandai" / "dataset-1_walk_normal_001.bvh"
    if walk.is_file():
        bandai = Document.open(walk)
        assert metres_per_unit(bandai.skeleton) == 0.01
        assert format_length(3.0, bandai.skeleton) == "3 units (3 cm)"
