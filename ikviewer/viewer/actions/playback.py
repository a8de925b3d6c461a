"""Playback and frames: the timeline's clock, stepping, and the row shown."""

from __future__ import annotations

import numpy as np

from ikviewer.viewer.actions.goals import _anchor_goals
from ikviewer.viewer.actions.pose import ball_to_effector
from ikviewer.viewer.actions.solve import _refresh_fk, _settle_if_reached, _unsettle
from ikviewer.viewer.state import AppState


def has_timeline(state: AppState) -> bool:
    """True when the motion has more than one frame (then the timeline shows)."""
    document = state.session.document
    return document.loaded.motion is not None and document.clip.n_frames > 1


def toggle_playback(state: AppState) -> None:
    """Space: play or pause the motion (nothing for a single frame)."""
    if has_timeline(state):
        set_playing(state, not state.session.clock.playing)


def set_playing(state: AppState, playing: bool) -> None:
    """Play (True) or pause the motion. A pause stops on the frame shown: the clock ran on
    since that frame was drawn, and a paused clock ahead of the picture would make the next
    step start from a frame nobody saw."""
    if not has_timeline(state):
        return
    clock = state.session.clock
    if playing:
        clock.play()
    else:
        clock.pause()
        clock.seek(state.session.document.row)


def step_frames(state: AppState, frames: int) -> None:
    """Left/Right: pause and go `frames` rows on from the frame shown (negative: back),
    wrapping when looping."""
    if not has_timeline(state):
        return
    clock = state.session.clock
    clock.pause()
    clock.seek(state.session.document.row + int(frames))
    show_row(state, clock.frame_index)


def go_to_end(state: AppState, last: bool) -> None:
    """Shift+Left/Right: pause on the first (False) or the last (True) frame."""
    if not has_timeline(state):
        return
    clock = state.session.clock
    clock.pause()
    clock.seek(clock.n_frames - 1 if last else 0)
    show_row(state, clock.frame_index)


def set_loop(state: AppState, loop: bool) -> None:
    """Loop the playback at the ends (else stop at the last frame)."""
    state.session.clock.loop = bool(loop)


def set_speed(state: AppState, speed: float) -> None:
    """Playback rate (1 = the file's frame rate), clamped to 0.05..4."""
    state.session.clock.speed = float(np.clip(float(speed), 0.05, 4.0))


def update_playback(state: AppState) -> None:
    """Once per loop frame: while playing, show the clock's row (edits applied live)."""
    clock = state.session.clock
    if has_timeline(state) and clock.playing:
        show_row(state, clock.frame_index)


def motion_frame_numbers(state: AppState) -> np.ndarray:
    """The frame numbers the frame slider can pick ((0,) when there is no motion)."""
    motion = state.session.document.loaded.motion
    if motion is None:
        return np.zeros(0, dtype=int)
    if state.session.document.loaded.skeleton.source_format == "bvh":
        return np.arange(1, motion.n_frames + 1)
    return np.asarray(motion.frame_numbers, dtype=int)


def set_motion_frame(state: AppState, frame_number: int) -> bool:
    """Show motion frame `frame_number` (the file's number: AMC number, BVH row from 1).

    The pose shown before is kept in the clip (edits are never lost by choosing another
    frame); the new frame shows its edited values with the ball on its end effector, and the
    camera moves with the root (or the hips a root left at the origin carries), so a subject
    walking across the room stays in view.
    """
    clip = state.session.document.clip
    if state.session.document.loaded.motion is None or not clip.has_frame(frame_number):
        state.ui.error_message = f"frame {frame_number} does not exist"
        return False
    state.ui.error_message = ""
    row = clip.index(frame_number)
    state.session.clock.seek(row)
    show_row(state, row)
    return True


def show_row(state: AppState, row: int) -> None:
    """Show clip row `row` (see `set_motion_frame`); nothing happens for the current row."""
    document = state.session.document
    if row == document.row and document.frame is not None:
        return
    followed = document.followed_bone
    root_before = state.session.fk.start_world[followed].copy()
    document.go_to_row(row)
    _unsettle(state)
    _refresh_fk(state)
    if state.session.goals_mode:
        _anchor_goals(state)
    else:
        ball_to_effector(state)
    _settle_if_reached(state)
    state.view.camera.translate(state.session.fk.start_world[followed] - root_before)
