"""Tests for ikviewer.edit.clock: time to frame, speed, loop, step, seek on a fake clock."""

from __future__ import annotations

import pytest

from ikviewer.edit.clock import PlaybackClock


class FakeTime:
    """A time source the test moves by hand."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_playing_maps_time_to_frames_and_loops() -> None:
    """At 120 fps, 0.5 s is frame 60; past the end it wraps."""
    now = FakeTime()
    clock = PlaybackClock(100, 1 / 120, now=now)
    assert clock.frame_index == 0 and not clock.playing
    clock.play()
    now.t += 0.5
    assert clock.frame_index == 60
    now.t += 0.5  # 1.0 s = 120 frames, the clip has 100
    assert clock.frame_index == 20


def test_without_loop_it_stops_at_the_last_frame_and_replays_from_the_start() -> None:
    """No loop: stops (paused) at the end; play() starts again from frame 0."""
    now = FakeTime()
    clock = PlaybackClock(10, 0.1, loop=False, now=now)
    clock.play()
    now.t += 5.0
    assert clock.frame_index == 9 and not clock.playing
    clock.play()
    assert clock.frame_index == 0 and clock.playing


def test_speed_changes_keep_the_position() -> None:
    """Changing speed mid-play causes no jump; half speed advances half as fast."""
    now = FakeTime()
    clock = PlaybackClock(1000, 0.01, now=now)
    clock.play()
    now.t += 1.0
    assert clock.frame_index == 100
    clock.speed = 0.5
    assert clock.frame_index == 100
    now.t += 1.0
    assert clock.frame_index == 150
    clock.speed = -1.0
    now.t += 0.5
    assert clock.frame_index == 100


def test_pause_step_and_seek() -> None:
    """Pause holds the frame; step pauses and moves; seek clamps or wraps."""
    now = FakeTime()
    clock = PlaybackClock(50, 0.02, now=now)
    clock.play()
    now.t += 0.2
    clock.pause()
    now.t += 10.0
    assert clock.frame_index == 10
    clock.play()
    clock.step(3)
    assert clock.frame_index == 13 and not clock.playing
    clock.step(-20)
    assert clock.frame_index == 43  # wraps when looping
    clock.seek(55)
    assert clock.frame_index == 5
    clock.loop = False
    clock.seek(70)
    assert clock.frame_index == 49
    clock.toggle()
    assert clock.playing


def test_bad_arguments_are_refused() -> None:
    """No frames or a non-positive frame time is an error."""
    with pytest.raises(ValueError):
        PlaybackClock(0, 0.1)
    with pytest.raises(ValueError):
        PlaybackClock(10, 0.0)
