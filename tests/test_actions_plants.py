"""Tests of ikviewer.viewer.actions.plants (and the timeline strip): plants per foot, their
frames set as one undo step (typed, or an end dragged on the strip with real ImGui events),
and the toe pivot, checked by FK of the derived clip."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from conftest import mocap_file
from test_actions import make_state
from test_panels import HeadlessUi

from ikviewer.kinematics.fk import forward_kinematics_batch
from ikviewer.viewer import actions
from ikviewer.viewer.document import Document
from ikviewer.viewer.state import AppState

imgui = pytest.importorskip("imgui_bundle").imgui


def _walk(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> AppState:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    asf, amc = mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc")
    return make_state(Document.open(asf, motion=amc))


def _tip_drift(state: AppState, bone: str, first: int, last: int) -> float:
    """The largest distance of `bone`'s tip from its place at the middle frame over
    first..last, in the edited clip (FK computed here)."""
    document = state.session.document
    clip, skeleton = document.clip, document.skeleton
    rows = np.arange(clip.index(first), clip.index(last) + 1)
    tips = forward_kinematics_batch(skeleton, clip.values[rows]).end_world[
        :, skeleton.index(bone)]
    middle = tips[len(rows) // 2]
    return float(np.max(np.linalg.norm(tips - middle, axis=1)))


def test_the_feet_and_their_toes_are_found(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    """CMU: lfoot (toe ltoes) on the left, rfoot (toe rtoes) on the right."""
    state = _walk(tmp_path, monkeypatch)
    feet = actions.plant_feet(state)
    assert [(f.bone, f.side, f.toe) for f in feet] == [("lfoot", "left", "ltoes"),
                                                      ("rfoot", "right", "rtoes")]


def test_plant_here_on_either_foot(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """With the chain on the right arm, "Plant rfoot here" plants the right foot around the
    frame shown; its tip then holds."""
    state = _walk(tmp_path, monkeypatch)
    assert state.session.document.skeleton.bones[state.session.document.chain.end].name == (
        "rhand")
    assert actions.set_motion_frame(state, 200)
    assert actions.plant_foot_here(state, "rfoot")
    (plant,) = state.session.clip_edit.edit.plants
    assert (plant.bone, plant.first, plant.last) == ("rfoot", 190, 210)
    assert _tip_drift(state, "rfoot", 190, 210) <= 2e-3


def test_a_plants_frames_change_as_one_step(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    """Plant 0's frames set to a wider range: the plant holds over it; one undo restores
    the plant and the clip bit for bit; a range past the clip is cut to it."""
    state = _walk(tmp_path, monkeypatch)
    assert actions.detect_foot_plants(state)
    clip_edit = state.session.clip_edit
    plant = clip_edit.edit.plants[0]
    before = state.session.document.clip.values.copy()
    depth = actions.undo_depth(state)
    assert actions.set_plant_range(state, 0, plant.first - 3, plant.last + 2)
    new = clip_edit.edit.plants[0]
    assert (new.bone, new.first, new.last) == (plant.bone, plant.first - 3, plant.last + 2)
    assert actions.undo_depth(state) == depth + 1
    assert actions.undo(state)
    assert clip_edit.edit.plants[0] == plant
    np.testing.assert_array_equal(state.session.document.clip.values, before)
    numbers = state.session.document.clip.frame_numbers
    assert actions.set_plant_range(state, 0, -50, plant.last)
    assert clip_edit.edit.plants[0].first == int(numbers[0])


def test_toe_pivot_plants_the_toe_and_lets_the_heel_lift(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """A plant of lfoot switched to its toe: the plant is on ltoes, the toe tip holds over
    the frames, the foot is free to turn (its tip is not held); switched back it is lfoot."""
    state = _walk(tmp_path, monkeypatch)
    assert actions.set_motion_frame(state, 120)
    assert actions.plant_foot_here(state, "lfoot")
    plant = state.session.clip_edit.edit.plants[0]
    assert actions.set_plant_toe_pivot(state, 0, True)
    toe_plant = state.session.clip_edit.edit.plants[0]
    assert (toe_plant.bone, toe_plant.first, toe_plant.last) == ("ltoes", plant.first,
                                                                 plant.last)
    assert _tip_drift(state, "ltoes", plant.first, plant.last) <= 2e-3
    report = state.session.clip_edit.report.plants[0]
    assert report.bone == "ltoes" and report.max_drift <= 2e-3
    assert actions.set_plant_toe_pivot(state, 0, False)
    assert state.session.clip_edit.edit.plants[0].bone == "lfoot"
    assert not actions.set_plant_toe_pivot(state, 0, False)  # already on the foot


@pytest.fixture
def ui(monkeypatch: pytest.MonkeyPatch) -> Iterator[HeadlessUi]:
    headless = HeadlessUi(monkeypatch, (1280, 720))
    try:
        yield headless
    finally:
        headless.close()


def test_dragging_a_plant_end_on_the_strip(ui: HeadlessUi, tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    """Press on a plant's last frame on the timeline's strip, drag right, let go: the plant
    ends later (one undo step)."""
    state = _walk(tmp_path, monkeypatch)
    assert actions.set_motion_frame(state, 200)
    assert actions.plant_foot_here(state, "rfoot")
    depth = actions.undo_depth(state)
    ui.frame(state, 3)
    x0, y0, x1, y1 = ui.rects["##keys"]
    clip = state.session.document.clip
    grab = imgui.get_style().grab_min_size
    span, last_row = (x1 - x0) - grab, clip.n_frames - 1

    def x_of(frame: int) -> float:
        return x0 + grab / 2.0 + span * clip.index(frame) / last_row

    y = (y0 + y1) / 2.0
    ui.io.add_mouse_pos_event(x_of(210), y)
    ui.frame(state)
    ui.io.add_mouse_button_event(0, True)
    ui.frame(state)
    for step in range(1, 4):
        ui.io.add_mouse_pos_event(x_of(210) + 30.0 * step / 3, y)
        ui.frame(state)
    ui.io.add_mouse_button_event(0, False)
    ui.frame(state, 2)
    plant = state.session.clip_edit.edit.plants[0]
    assert plant.first == 190 and plant.last > 215
    assert actions.undo_depth(state) == depth + 1
    assert state.ui.plant_drag is None
