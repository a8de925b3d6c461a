"""The `--trace` writer: one JSON object per frame (JSON Lines), flushed every frame."""

from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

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
    rotation: tuple[tuple[float, float, float], ...] | None = None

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
            "rotation": None if self.rotation is None else [[_finite(v) for v in row]
                                                            for row in self.rotation],
        }


Rect = tuple[float, float, float, float]  # left, top, right, bottom: window pixels


@dataclass(frozen=True)
class ScreenItem:
    """A window or a widget on screen, for X input to aim at.

    Attributes:
        name: an ImGui window's name ("##timeline", "Replace file?", "##Tooltip_00", ...) or
            a widget's ("Detect foot plants", "goal 0 rotation", "menu: Mirror pose", ...).
        rect: (left, top, right, bottom) window pixels from the top-left.
    """

    name: str
    rect: Rect

    def to_dict(self) -> dict:
        return {"name": self.name, "rect": [_finite(v) for v in self.rect]}


@dataclass(frozen=True)
class GizmoTrace:
    """The rotation gizmo drawn this frame (`ikviewer.viewer.gizmo_screen`).

    Attributes:
        goal: the orientation goal it turns (index in the trace's goals).
        centre: (2,) the rings' centre, window pixels.
        screen_ring_px: the outer ring's radius, pixels.
        grab: for the world X, Y, Z rings a point to press on, or None (seen edge-on).
        dragging: the gizmo is being turned.
    """

    goal: int
    centre: tuple[float, float]
    screen_ring_px: float
    grab: tuple[tuple[float, float] | None, ...]
    dragging: bool

    def to_dict(self) -> dict:
        return {
            "goal": int(self.goal),
            "centre": [_finite(v) for v in self.centre],
            "screen_ring_px": _finite(self.screen_ring_px),
            "grab": {axis: None if point is None else [_finite(v) for v in point]
                     for axis, point in zip("xyz", self.grab, strict=True)},
            "dragging": bool(self.dragging),
        }


@dataclass(frozen=True)
class EditTrace:
    """The clip edit: its keys and plants, and the Plants section's note.

    Attributes:
        keys: (frame, before, after, bones) per key; file frame numbers.
        plants: (bone, first, last) per plant; file frame numbers.
        plants_note: what the last detection left out, in plain words ('' = nothing).
    """

    keys: tuple[tuple[int, int, int, tuple[str, ...]], ...] = ()
    plants: tuple[tuple[str, int, int], ...] = ()
    plants_note: str = ""

    def to_dict(self) -> dict:
        return {
            "keys": [{"frame": int(f), "before": int(b), "after": int(a), "bones": list(bones)}
                     for f, b, a, bones in self.keys],
            "plants": [{"bone": bone, "first": int(first), "last": int(last)}
                       for bone, first, last in self.plants],
            "plants_note": self.plants_note,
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
        distance: |end - target| in file units (NaN, null in the JSON, in goals mode with no
            reach goal: no ball to measure to).
        ik_iterations: IK iterations done this frame.
        ik_ms: IK time this frame, milliseconds.
        state: "converged" | "moving" | "unreachable" | "paused".
        dragging: True while the ball is being dragged.
        clip_frame: the file's frame number shown, or None without a motion.
        playing: the motion is playing.
        undo_depth: how many steps Ctrl+Z can undo.
        goals: one `GoalTrace` per goal (the first position goal is the one the fields
            above describe).
        windows: the ImGui windows shown this frame (panels, dialogs, menus, tooltips).
        widgets: the named widgets drawn this frame (buttons, fields, menu items).
        gizmo: the rotation gizmo, or None when none shows.
        edit: the clip edit, or None without a clip.
        error: the error shown over the scene ('' = none).
        kernels: where the compiled IK kernels are (`compiled_switch.Phase`): "idle" (not
            asked for yet), "caching" (a child compiles them or finds them cached),
            "loading" (this process loads them), "ready", "on" (the IK runs compiled) or
            "off" (switched off or failed); numpy runs the IK in all but "on".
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
    windows: tuple[ScreenItem, ...] = ()
    widgets: tuple[ScreenItem, ...] = ()
    gizmo: GizmoTrace | None = None
    edit: EditTrace | None = None
    error: str = ""
    kernels: str = "idle"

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
            "distance": None if math.isnan(self.distance) else _finite(self.distance),
            "ik_iterations": int(self.ik_iterations),
            "ik_ms": _finite(self.ik_ms),
            "state": self.state,
            "dragging": bool(self.dragging),
            "clip_frame": None if self.clip_frame is None else int(self.clip_frame),
            "playing": bool(self.playing),
            "undo_depth": int(self.undo_depth),
            "goals": [goal.to_dict() for goal in self.goals],
            "windows": [item.to_dict() for item in self.windows],
            "widgets": [item.to_dict() for item in self.widgets],
            "gizmo": None if self.gizmo is None else self.gizmo.to_dict(),
            "edit": None if self.edit is None else self.edit.to_dict(),
            "error": self.error,
            "kernels": self.kernels,
        }
        return json.dumps(data, separators=(", ", ": "))


def _finite(value: float) -> float:
    # JSON has no NaN/inf; a point behind the camera projects to a huge number, clamp it.
    # (Plain floats: np.clip on one number took ~10 us, and a record has 70-100 of them.)
    number = float(value)
    if math.isnan(number):
        return 0.0
    return -1e9 if number < -1e9 else (1e9 if number > 1e9 else number)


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
