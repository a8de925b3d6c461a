"""Window test of issue 22 defects 2 and 5 under Xvfb with real X input, on a clip: a ball
drag at a clip frame becomes a key (one undo step, in the recovery file a few seconds later,
and in the saved clip over the key's fade window, not on one frame only); Ctrl+S saves the
clip and removes the recovery file; after kill -9 and a restart nothing is offered again and
the clip opens as saved on disk left it (the original pose, no undo step). Without the save, the
recovery dialog after kill -9 brings the key back ("Restore", found on screen)."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from test_app_xvfb import SIZE, Viewer, _long_clip, display, xdotool  # noqa: F401 (fixtures)
from test_app_xvfb_dialogs import _scene_px, _wait_buttons
from xvfb import drag

pytestmark = pytest.mark.gui


def _wait_until(condition, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return bool(condition())


def _recovery_files(cache: Path) -> list[Path]:
    folder = cache / "ikviewer" / "recovery"
    return sorted(folder.glob("*.json")) if folder.is_dir() else []


def test_a_drag_on_a_clip_is_a_key_in_the_recovery_file_and_a_save_removes_it(
        display: str, tmp_path: Path, xdotool, monkeypatch) -> None:  # noqa: F811
    from ikviewer.formats.amc import read_amc
    from ikviewer.resources import default_skeleton_path
    from ikviewer.viewer.document import Document

    cache = tmp_path / "cache"
    monkeypatch.setenv("XDG_CACHE_HOME", str(cache))  # the viewer's environment copies ours
    amc = _long_clip(tmp_path)
    asf = default_skeleton_path()
    saved = tmp_path / "long_edited.amc"  # the File section's default save path
    skeleton = Document.open().skeleton
    original = read_amc(amc, skeleton).frames

    run = Viewer(display, tmp_path / "t.jsonl", str(asf), "--motion", str(amc))
    try:
        start = run.wait_frames(10)[-1]
        assert start["clip_frame"] == 1 and start["undo_depth"] == 0
        assert _recovery_files(cache) == []
        x0, y0 = start["target_screen"]
        drag(xdotool, (x0, y0), (x0 + 45, y0 + 60))
        records = run.wait_for(lambda r: not r["dragging"] and r["undo_depth"] >= 1
                               and r["state"] != "moving", after=len(run.records()) - 1)
        keyed = records[-1]
        assert keyed["undo_depth"] == 1, "the released drag is one undo step"
        assert np.linalg.norm(np.array(keyed["end"]) - np.array(start["end"])) > 2.0
        # The key reaches the recovery file within its write interval (2 s), frame 1 in it.
        assert _wait_until(lambda: len(_recovery_files(cache)) == 1, 8.0), \
            "no recovery file after the drag"
        record = json.loads(_recovery_files(cache)[0].read_text())
        keys = record["edit"]["keys"]
        assert len(keys) == 1 and keys[0]["frame"] == keyed["clip_frame"] == 1, keys

        assert not saved.exists()
        xdotool("mousemove", SIZE[0] - 420, SIZE[1] - 200)  # over the scene, off the panels
        time.sleep(0.2)
        xdotool("key", "ctrl+s")
        assert _wait_until(saved.is_file, 15.0), "Ctrl+S wrote no clip"
        assert _wait_until(lambda: _recovery_files(cache) == [], 5.0), \
            "the recovery file outlived a successful save"
        values = read_amc(saved, skeleton).frames
        assert values.shape == original.shape
        changed = np.flatnonzero(np.abs(values - original).max(axis=1) > 1e-6)
        assert 0 in changed, "the keyed frame was not saved"
        assert len(changed) > 1, "the key changed one frame only (no fade window)"
        assert np.all(np.diff(changed) == 1), f"the changed frames are not one window: {changed}"
        assert original == pytest.approx(read_amc(amc, skeleton).frames, abs=0)  # untouched
    finally:
        if run.process.poll() is None:
            run.process.send_signal(signal.SIGKILL)  # a crash: nothing runs on the way out
            run.process.wait(timeout=10)

    assert _recovery_files(cache) == []
    again = Viewer(display, tmp_path / "t2.jsonl", str(asf), "--motion", str(amc))
    try:
        records = again.wait_frames(30)
        time.sleep(0.5)
        records = again.records()
        # Nothing to recover: no undo step, the clip's own first frame, and still no file.
        assert all(r["undo_depth"] == 0 for r in records)
        assert records[-1]["end"] == pytest.approx(start["end"], abs=1e-6)
        assert _recovery_files(cache) == []
    finally:
        again.stop()


def test_a_drag_on_a_clip_comes_back_from_the_recovery_file_after_kill_9(
        display: str, tmp_path: Path, xdotool, monkeypatch) -> None:  # noqa: F811
    """Drag at a clip frame, kill -9 once the recovery file holds the key, restart: the
    recovery dialog shows; its "Restore" (found on screen) brings the key back as one undo
    step, the hand where the drag left it."""
    from ikviewer.resources import default_skeleton_path

    cache = tmp_path / "cache"
    monkeypatch.setenv("XDG_CACHE_HOME", str(cache))
    amc = _long_clip(tmp_path)
    args = (str(default_skeleton_path()), "--motion", str(amc))
    run = Viewer(display, tmp_path / "t.jsonl", *args)
    try:
        start = run.wait_frames(10)[-1]
        x0, y0 = start["target_screen"]
        drag(xdotool, (x0, y0), (x0 + 45, y0 + 60))
        keyed = run.wait_for(lambda r: not r["dragging"] and r["undo_depth"] >= 1
                             and r["state"] != "moving", after=len(run.records()) - 1)[-1]
        assert keyed["undo_depth"] == 1
        assert _wait_until(lambda: len(_recovery_files(cache)) == 1, 8.0)
    finally:
        if run.process.poll() is None:
            run.process.send_signal(signal.SIGKILL)
            run.process.wait(timeout=10)

    again = Viewer(display, tmp_path / "t2.jsonl", *args)
    try:
        opened = again.wait_frames(10)[-1]
        assert opened["undo_depth"] == 0
        assert opened["end"] == pytest.approx(start["end"], abs=1e-6)  # the file as it is
        buttons = _wait_buttons(display, 2)  # Restore, Discard
        assert len(buttons) == 2, f"no recovery dialog: {buttons} (scene {_scene_px()})"
        xdotool("mousemove", *buttons[0])
        time.sleep(0.3)
        xdotool("click", 1)
        records = again.wait_for(lambda r: r["undo_depth"] == 1, after=len(again.records()) - 1)
        restored = records[-1]
        assert restored["undo_depth"] == 1, "Restore made no undo step"
        assert restored["clip_frame"] == 1
        assert restored["end"] == pytest.approx(keyed["end"], abs=1e-3)
    finally:
        again.stop()


def test_an_unreachable_drag_let_go_on_a_clip_reads_what_the_ball_shows(
        display: str, tmp_path: Path, xdotool, monkeypatch) -> None:  # noqa: F811
    """The ball dragged 300 pixels above the hand (out of the arm's reach: "unreachable"
    while held) and let go at a clip frame: the key holds what was reached, the ball is back
    on the hand, and the State the trace records is converged beside a distance of 0 (it
    stayed "unreachable")."""
    from ikviewer.resources import default_skeleton_path

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    run = Viewer(display, tmp_path / "t.jsonl", str(default_skeleton_path()), "--motion",
                 str(_long_clip(tmp_path)))
    try:
        start = run.wait_frames(10)[-1]
        x0, y0 = start["target_screen"]
        drag(xdotool, (x0, y0), (x0, max(y0 - 300, 20)), hold_s=1.0)
        records = run.wait_for(lambda r: not r["dragging"] and r["undo_depth"] >= 1
                               and r["state"] != "moving", after=len(run.records()) - 1)
        held = [r for r in run.records() if r["dragging"]]
        assert held and held[-1]["state"] == "unreachable", "the drag was within reach"
        keyed = records[-1]
        assert keyed["edit"]["keys"], "the drag made no key"
        assert keyed["target"] == pytest.approx(keyed["end"], abs=1e-6)  # ball on the hand
        assert keyed["distance"] == pytest.approx(0.0, abs=1e-6)
        assert keyed["state"] == "converged", keyed["state"]
    finally:
        run.stop()
