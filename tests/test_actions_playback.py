"""Tests of viewer/actions/playback.py: a pause stops on the frame shown and a step moves
exactly one frame from it, however far the clock ran on since the last picture."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from test_actions import make_state

from ikviewer.edit.clock import PlaybackClock
from ikviewer.model import Motion
from ikviewer.resources import default_skeleton_path
from ikviewer.viewer import actions
from ikviewer.viewer.document import Document


class FakeTime:
    """A time source the test moves by hand (seconds)."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _playing_state(tmp_path: Path):
    from ikviewer.formats.amc import write_amc

    skeleton = Document.open().skeleton
    frames = np.zeros((120, skeleton.n_dofs))
    frames[:, skeleton.dof_slice(skeleton.index("rhumerus"))] = np.linspace(0, 1, 120)[:, None]
    amc = tmp_path / "long.amc"
    write_amc(amc, Motion(skeleton, frames, np.arange(1, 121), 1.0 / 120.0))
    state = make_state(Document.open(default_skeleton_path(), motion=amc))
    fake = FakeTime()
    state.session.clock = PlaybackClock(120, 1.0 / 120.0, now=fake)
    return state, fake


def test_a_step_after_a_pause_moves_one_frame_from_the_frame_shown(tmp_path: Path) -> None:
    """Four play/pause cycles, each time the clock 3.5 frames past the picture when the key
    comes: Right shows the shown frame + 1, then Left the shown frame again."""
    state, fake = _playing_state(tmp_path)
    for _ in range(4):
        actions.toggle_playback(state)
        fake.now += 10.3 / 120.0
        actions.update_playback(state)  # a picture is drawn
        shown = state.session.document.frame
        fake.now += 3.5 / 120.0  # the clock runs on till the key arrives
        actions.toggle_playback(state)  # Space: pause
        assert state.session.document.frame == shown
        actions.step_frames(state, 1)
        assert state.session.document.frame == shown + 1
        actions.step_frames(state, -1)
        assert state.session.document.frame == shown


def test_a_step_while_playing_goes_from_the_frame_shown(tmp_path: Path) -> None:
    """Right while playing pauses and moves one frame on from the picture, not from the
    clock's time."""
    state, fake = _playing_state(tmp_path)
    actions.set_playing(state, True)
    fake.now += 20.2 / 120.0
    actions.update_playback(state)
    shown = state.session.document.frame
    fake.now += 2.7 / 120.0
    actions.step_frames(state, 1)
    assert state.session.document.frame == shown + 1
    assert not state.session.clock.playing


def test_stepping_past_the_last_frame_wraps_when_looping(tmp_path: Path) -> None:
    """Right on the last frame of a looping clip shows the first; Left there the last."""
    state, _ = _playing_state(tmp_path)
    actions.go_to_end(state, last=True)
    actions.step_frames(state, 1)
    assert state.session.document.frame == 1
    actions.step_frames(state, -1)
    assert state.session.document.frame == 120
