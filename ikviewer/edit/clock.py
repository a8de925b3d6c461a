"""A playback clock: clip time to frame, with speed, loop, step and seek (a plain object).

Modelled on moderngl-window's ``timers/clock.py``: the clock reads a monotonic time source
when asked, so a viewer just queries ``clock.frame_index`` once per rendered frame::

    clock = PlaybackClock(n_frames=517, frame_time_s=1 / 120)
    clock.play()                      # starts from the current time
    row = clock.frame_index           # 0..n_frames-1 for the clip's rows
    clock.speed = 0.5                 # slower, without a jump
    clock.step(+1); clock.seek(200)   # pause and go one row on / to row 200
    clock.loop = False                # stop (paused) at the last frame instead of wrapping

Frame ``i`` covers clip time ``[i dt, (i + 1) dt)``; the clip lasts ``n_frames dt``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable


class PlaybackClock:
    """Playback position of a clip.

    Args:
        n_frames: number of rows (>= 1).
        frame_time_s: seconds per frame (> 0).
        speed: playback rate (1 = real time; negative plays backwards).
        loop: wrap at the ends (else stop there, paused).
        now: the time source in seconds (default ``time.perf_counter``; tests pass a fake).
    """

    def __init__(self, n_frames: int, frame_time_s: float, speed: float = 1.0,
                 loop: bool = True, now: Callable[[], float] = time.perf_counter) -> None:
        if n_frames < 1 or not frame_time_s > 0:
            raise ValueError("a clock needs at least one frame and a positive frame time")
        self.n_frames = int(n_frames)
        self.frame_time_s = float(frame_time_s)
        self.loop = loop
        self._now = now
        self._speed = float(speed)
        self._base_time = 0.0  # clip time at _base_wall
        self._base_wall: float | None = None  # None: paused

    @property
    def duration_s(self) -> float:
        """Length of the clip in seconds."""
        return self.n_frames * self.frame_time_s

    @property
    def playing(self) -> bool:
        """True while the time runs (False when paused or stopped at an end)."""
        if self._base_wall is not None:
            self.time_s  # noqa: B018 (reading the time stops the clock at an end)
        return self._base_wall is not None

    @property
    def time_s(self) -> float:
        """Clip time in [0, duration), seconds. Setting it seeks (keeps playing or paused)."""
        if self._base_wall is None:
            return self._base_time
        raw = self._base_time + (self._now() - self._base_wall) * self._speed
        if self.loop:
            return raw % self.duration_s
        end = self.duration_s - self.frame_time_s * 0.5  # inside the last frame
        if raw >= end or (raw < 0.0 if self._speed >= 0 else raw <= 0.0):
            self._base_time = min(max(raw, 0.0), end)
            self._base_wall = None
            return self._base_time
        return raw

    @time_s.setter
    def time_s(self, value: float) -> None:
        value = float(value)
        if self.loop:
            value %= self.duration_s
        else:
            value = min(max(value, 0.0), self.duration_s - self.frame_time_s * 0.5)
        self._base_time = value
        if self._base_wall is not None:
            self._base_wall = self._now()

    @property
    def frame_index(self) -> int:
        """The row shown now: ``floor(time / dt)``, in 0..n_frames-1."""
        return min(int(math.floor(self.time_s / self.frame_time_s + 1e-9)), self.n_frames - 1)

    @property
    def speed(self) -> float:
        """Playback rate; changing it keeps the current time (no jump)."""
        return self._speed

    @speed.setter
    def speed(self, value: float) -> None:
        current = self.time_s
        self._speed = float(value)
        self._base_time = current
        if self._base_wall is not None:
            self._base_wall = self._now()

    def play(self) -> None:
        """Run from the current time (from the start again when stopped at the end)."""
        if self._base_wall is not None:
            return
        if not self.loop and self.frame_index == (self.n_frames - 1 if self._speed > 0 else 0):
            self._base_time = 0.0 if self._speed > 0 else self.duration_s - self.frame_time_s / 2
        self._base_wall = self._now()

    def pause(self) -> None:
        """Stop the time where it is."""
        if self._base_wall is not None:
            self._base_time = self.time_s
            self._base_wall = None

    def toggle(self) -> None:
        """Pause when playing, play when paused."""
        if self.playing:
            self.pause()
        else:
            self.play()

    def seek(self, frame_index: int) -> None:
        """Go to the start of row `frame_index` (clamped, or wrapped when looping)."""
        if self.loop:
            frame_index %= self.n_frames
        frame_index = min(max(int(frame_index), 0), self.n_frames - 1)
        self.time_s = frame_index * self.frame_time_s

    def step(self, frames: int = 1) -> None:
        """Pause and move `frames` rows on (negative: back)."""
        self.pause()
        self.seek(self.frame_index + frames)
