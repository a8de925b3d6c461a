"""Tests of the --trace writer: exact keys, JSON Lines, flushing, FPS over the last second."""

from __future__ import annotations

import json
import math

import pytest

from ikviewer.errors import UsageError
from ikviewer.viewer.trace import (
    EditTrace,
    FpsCounter,
    GizmoTrace,
    GoalTrace,
    ScreenItem,
    TraceRecord,
    TraceWriter,
)

KEYS = [
    "frame", "time", "fps", "target", "target_screen", "end", "end_screen", "distance",
    "ik_iterations", "ik_ms", "state", "dragging", "clip_frame", "playing", "undo_depth",
    "goals", "windows", "widgets", "gizmo", "edit", "error", "kernels",
]


def _record(**changes: object) -> TraceRecord:
    fields = dict(
        frame=3, time=0.05, fps=120.0, target=(1.0, 2.0, 3.0), target_screen=(640.5, 360.25),
        end=(1.5, 2.0, 3.0), end_screen=(650.0, 360.0), distance=0.5, ik_iterations=10,
        ik_ms=1.25, state="moving", dragging=True,
    )
    fields.update(changes)
    return TraceRecord(**fields)  # type: ignore[arg-type]


def test_record_has_exactly_the_documented_keys_in_order() -> None:
    """A record serialises to the issue's keys, in its order, with the right JSON types."""
    data = json.loads(_record().to_json())
    assert list(data) == KEYS
    assert data["frame"] == 3 and isinstance(data["frame"], int)
    assert data["target"] == [1.0, 2.0, 3.0]
    assert data["target_screen"] == [640.5, 360.25]
    assert data["state"] == "moving"
    assert data["dragging"] is True
    assert isinstance(data["ik_iterations"], int)


def test_record_never_writes_nan_or_infinity() -> None:
    """Non-finite numbers (a point behind the camera) become finite JSON numbers."""
    line = _record(distance=float("nan"), target_screen=(float("inf"), -float("inf"))).to_json()
    assert "NaN" not in line and "Infinity" not in line
    data = json.loads(line)
    assert all(math.isfinite(v) for v in data["target_screen"])


def test_record_rejects_an_unknown_state() -> None:
    """Only converged, moving, unreachable and paused are valid states."""
    with pytest.raises(ValueError):
        _record(state="done").to_json()


def test_writer_flushes_each_line(tmp_path) -> None:
    """Each written record is readable from the file at once (one JSON object per line)."""
    path = tmp_path / "t.jsonl"
    writer = TraceWriter(path)
    writer.write(_record(frame=0))
    assert json.loads(path.read_text().splitlines()[0])["frame"] == 0
    writer.write(_record(frame=1))
    lines = path.read_text().splitlines()
    assert [json.loads(line)["frame"] for line in lines] == [0, 1]
    writer.close()
    writer.close()  # idempotent


def test_writer_reports_an_unwritable_path(tmp_path) -> None:
    """A trace in a missing folder is a UsageError, not a traceback."""
    with pytest.raises(UsageError):
        TraceWriter(tmp_path / "missing" / "t.jsonl")


def test_fps_counts_frames_over_the_last_second() -> None:
    """100 frames 10 ms apart read as 100 fps; older frames drop out of the window."""
    counter = FpsCounter()
    assert counter.fps() == 0.0
    for i in range(300):
        fps = counter.tick(i * 0.010)
    assert fps == pytest.approx(100.0, rel=1e-6)
    # Slow down to 20 ms frames: after more than a second only the new rate counts.
    t = 299 * 0.010
    for _ in range(80):
        t += 0.020
        fps = counter.tick(t)
    assert fps == pytest.approx(50.0, rel=1e-6)


def test_clip_and_goal_fields_in_the_issues_form() -> None:
    """clip_frame (int or null), playing, undo_depth and goals with their exact keys; null
    where a kind has none, never NaN."""
    goals = (
        GoalTrace("rhand", "position", (1.0, 2.0, 3.0), (640.0, 360.0), 0.25, None, False),
        GoalTrace("lhand", "orientation", None, None, None, float("nan"), True),
    )
    data = json.loads(_record(clip_frame=17, playing=True, undo_depth=2, goals=goals).to_json())
    assert data["clip_frame"] == 17 and data["playing"] is True and data["undo_depth"] == 2
    assert [list(g) for g in data["goals"]] == [["bone", "kind", "target", "screen",
                                                  "position_error", "orientation_error_deg",
                                                  "reached", "rotation"]] * 2
    assert data["goals"][0] == {"bone": "rhand", "kind": "position", "target": [1.0, 2.0, 3.0],
                                "screen": [640.0, 360.0], "position_error": 0.25,
                                "orientation_error_deg": None, "reached": False,
                                "rotation": None}
    assert data["goals"][1]["target"] is None and data["goals"][1]["screen"] is None
    assert data["goals"][1]["orientation_error_deg"] == 0.0
    assert json.loads(_record().to_json())["clip_frame"] is None


def test_screen_items_gizmo_and_edit_in_their_documented_form() -> None:
    """Windows and widgets as {name, rect}, the gizmo's grab points per axis (null when a ring
    has none), the edit's keys and plants, a goal's rotation as rows; never NaN."""
    rotation = ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0))
    data = json.loads(_record(
        goals=(GoalTrace("rhand", "orientation", None, None, None, 0.5, True, rotation),),
        windows=(ScreenItem("##timeline", (310.0, 650.0, 990.0, 720.0)),),
        widgets=(ScreenItem("Save clip", (998.0, 524.0, float("nan"), 547.0)),),
        gizmo=GizmoTrace(0, (400.0, 150.0), 80.5, ((350.0, 190.0), None, (410.0, 99.0)), True),
        edit=EditTrace(((100, 30, 30, ("lhand", "lfoot")),), (("rfoot", 10, 40),),
                       "lfoot is planted around the key"),
        error="boom",
    ).to_json())
    assert data["goals"][0]["rotation"] == [list(row) for row in rotation]
    assert data["windows"] == [{"name": "##timeline", "rect": [310.0, 650.0, 990.0, 720.0]}]
    assert data["widgets"] == [{"name": "Save clip", "rect": [998.0, 524.0, 0.0, 547.0]}]
    assert data["gizmo"] == {"goal": 0, "centre": [400.0, 150.0], "screen_ring_px": 80.5,
                             "grab": {"x": [350.0, 190.0], "y": None, "z": [410.0, 99.0]},
                             "dragging": True}
    assert data["edit"] == {"keys": [{"frame": 100, "before": 30, "after": 30,
                                      "bones": ["lhand", "lfoot"]}],
                            "plants": [{"bone": "rfoot", "first": 10, "last": 40}],
                            "plants_note": "lfoot is planted around the key"}
    assert data["error"] == "boom"
    empty = json.loads(_record().to_json())
    assert empty["windows"] == [] and empty["gizmo"] is None and empty["edit"] is None
