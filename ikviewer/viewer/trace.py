"""The `--trace` writer: one JSON object per frame (JSON Lines), flushed every frame."""

from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from ikviewer.errors import UsageError

TRACE_STATES = ("converged", "moving", "unreachable", "paused")


@dataclass(frozen=True)
class GoalTrace:
    """One goal in a trace record (None where a kind has none).

    Attributes:
        bone: the goal's bone.
        kind: "position" | "orientation" | "pose" | "pin".
        target: (3,) the handle's target, world, file units, or None.
        screen: (2,) the handle's position in window pixels from the top-left, or None.
        position_error: file units, or None.
        orientation_error_deg: degrees, or None.
        reached: within epsilon (and the angle tolerance).
    """

    bone: str
    kind: str
    target: tuple[float, float, float] | None
    screen: tuple[float, float] | None
    position_error: float | None
    orientation_error_deg: float | None
    reached: bool

    def to_dict(self) -> dict:
        """The exact keys of the trace's "goals" entries, in order."""
        return {
            "bone": self.bone,
            "kind": self.kind,
            "target": None if self.target is None else [_finite(v) for v in self.target],
            "screen": None if self.screen is None else [_finite(v) for v in self.screen],
            "position_error": _maybe(self.position_error),
            "orientation_error_deg": _maybe(self.orientation_error_deg),
            "reached": bool(self.reached),
        }


def _maybe(value: float | None) -> float | None:
    return None if value is None else _finite(value)


@dataclass(frozen=True)
class TraceRecord:
    """What one frame reports. Screen positions are window pixels from the top-left.

    Attributes:
        frame: 0-based frame number.
        time: seconds since the first frame.
        fps: frames per second over the last second.
        target: (3,) target ball, world coordinates, file units.
        target_screen: (2,) the ball's projection, window pixels.
        end: (3,) end effector (tip of the end bone), world, file units.
        end_screen: (2,) its projection, window pixels.
        distance: |end - target| in file units.
        ik_iterations: IK iterations done this frame.
        ik_ms: IK time this frame, milliseconds.
        state: "converged" | "moving" | "unreachable" | "paused".
        dragging: True while the ball is being dragged.
        clip_frame: the file's frame number shown, or None without a motion.
        playing: the motion is playing.
        undo_depth: how many steps Ctrl+Z can undo.
        goals: one `GoalTrace` per goal (the first position goal is the one the fields
            above describe).
    """

    frame: int
    time: float
    fps: float
    target: tuple[float, float, float]
    target_screen: tuple[float, float]
    end: tuple[float, float, float]
    end_screen: tuple[float, float]
    distance: float
    ik_iterations: int
    ik_ms: float
    state: str
    dragging: bool
    clip_frame: int | None = None
    playing: bool = False
    undo_depth: int = 0
    goals: tuple[GoalTrace, ...] = ()

    def to_json(self) -> str:
        """The record as one line of JSON with exactly the documented keys, in order."""
        if self.state not in TRACE_STATES:
            raise ValueError(f"unknown state {self.state!r}")
        data = {
            "frame": int(self.frame),
            "time": _finite(self.time),
            "fps": _finite(self.fps),
            "target": [_finite(v) for v in self.target],
            "target_screen": [_finite(v) for v in self.target_screen],
            "end": [_finite(v) for v in self.end],
            "end_screen": [_finite(v) for v in self.end_screen],
            "distance": _finite(self.distance),
            "ik_iterations": int(self.ik_iterations),
            "ik_ms": _finite(self.ik_ms),
            "state": self.state,
            "dragging": bool(self.dragging),
            "clip_frame": None if self.clip_frame is None else int(self.clip_frame),
            "playing": bool(self.playing),
            "undo_depth": int(self.undo_depth),
            "goals": [goal.to_dict() for goal in self.goals],
        }
        return json.dumps(data, separators=(", ", ": "))


def _finite(value: float) -> float:
    # JSON has no NaN/inf; a point behind the camera projects to a huge number, clamp it.
    number = float(value)
    if math.isnan(number):
        return 0.0
    return float(np.clip(number, -1e9, 1e9))


class FpsCounter:
    """Frames per second over a sliding window (default: the last second)."""

    def __init__(self, window_s: float = 1.0) -> None:
        self._window_s = window_s
        self._times: deque[float] = deque()

    def tick(self, now_s: float) -> float:
        """Record a frame finished at `now_s` (seconds, monotonic); return the current FPS."""
        self._times.append(now_s)
        while len(self._times) > 1 and now_s - self._times[0] > self._window_s:
            self._times.popleft()
        return self.fps()

    def fps(self) -> float:
        """Frames per second over the window (0 before two frames)."""
        if len(self._times) < 2:
            return 0.0
        span = self._times[-1] - self._times[0]
        return (len(self._times) - 1) / span if span > 0 else 0.0


class TraceWriter:
    """Appends one JSON line per frame to a file and flushes it, so readers see it at once."""

    def __init__(self, path: str | Path) -> None:
        """Open (truncate) `path` for writing.

        Raises:
            UsageError: when the file cannot be created.
        """
        self.path = Path(path)
        try:
            self._handle: TextIO | None = self.path.open("w", encoding="utf-8")
        except OSError as error:
            raise UsageError(f"cannot write the trace {self.path}: {error.strerror}") from None

    def write(self, record: TraceRecord) -> None:
        """Write and flush one record."""
        if self._handle is None:
            raise ValueError("trace writer is closed")
        self._handle.write(record.to_json() + "\n")
        self._handle.flush()

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def __enter__(self) -> TraceWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
