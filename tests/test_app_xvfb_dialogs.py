"""Window test of issue 22 defect 1 under Xvfb with real X input: Ctrl+Q with unsaved
changes, then "Save clip" in the quit dialog over an existing earlier saved edit asks
"Replace file?" first: the file keeps its bytes and the viewer keeps running until the
answer; "Replace" then writes the edit (the key) and the quit goes on (exit 0).

The dialogs' buttons are found on a screenshot (tests/xvfb.py `modal_buttons`: the modal is
the only near-black box over the scene, whose bounds come from the app's panel layout), not
at hard-coded pixels."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from test_app_xvfb import SIZE, Viewer, _long_clip, display, xdotool  # noqa: F401 (fixtures)
from xvfb import click, drag, modal_buttons, screenshot

pytestmark = pytest.mark.gui


def _scene_px() -> tuple[int, int, int, int]:
    """The scene between the side panels, above the timeline (left, top, right, bottom)."""
    from ikviewer.viewer.layout import panel_layout

    layout = panel_layout(SIZE)
    return (round(layout.left_px), 0, round(SIZE[0] - layout.right_px), SIZE[1] - 100)


def _wait_buttons(display: str, count: int, timeout_s: float = 10.0) -> list[tuple[int, int]]:  # noqa: F811
    """The buttons of the modal once one with `count` buttons shows (else what shows)."""
    deadline = time.monotonic() + timeout_s
    buttons: list[tuple[int, int]] = []
    while time.monotonic() < deadline:
        buttons = modal_buttons(screenshot(display), _scene_px())
        if len(buttons) == count:
            return buttons
        time.sleep(0.2)
    return buttons


def test_save_clip_in_the_quit_dialog_asks_before_replacing_a_saved_edit(
        display: str, tmp_path: Path, xdotool, monkeypatch) -> None:  # noqa: F811
    from ikviewer.formats.amc import read_amc
    from ikviewer.resources import default_skeleton_path
    from ikviewer.viewer.document import Document

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    amc = _long_clip(tmp_path)
    earlier = tmp_path / "long_edited.amc"  # the default save path: an earlier saved edit
    earlier.write_bytes(amc.read_bytes())
    before = earlier.read_bytes()
    opened = amc.read_bytes()
    skeleton = Document.open().skeleton

    run = Viewer(display, tmp_path / "t.jsonl", str(default_skeleton_path()), "--motion",
                 str(amc))
    try:
        start = run.wait_frames(10)[-1]
        assert modal_buttons(screenshot(display), _scene_px()) == []  # no dialog yet
        x0, y0 = start["target_screen"]
        drag(xdotool, (x0, y0), (x0 + 45, y0 + 60))
        run.wait_for(lambda r: not r["dragging"] and r["undo_depth"] >= 1
                     and r["state"] != "moving", after=len(run.records()) - 1)
        xdotool("mousemove", SIZE[0] - 420, SIZE[1] - 200)  # over the scene, off the panels
        time.sleep(0.2)
        xdotool("key", "ctrl+q")
        unsaved = _wait_buttons(display, 3)  # Save clip, Discard, Cancel
        assert len(unsaved) == 3, f"no unsaved-changes dialog: {unsaved}"
        click(xdotool, unsaved[0])  # "Save clip"

        replace = _wait_buttons(display, 2)  # Replace, Cancel
        assert len(replace) == 2, f"no 'Replace file?' dialog: {replace}"
        time.sleep(1.0)
        assert run.process.poll() is None, "the viewer quit without an answer"
        assert earlier.read_bytes() == before, "the earlier edit was replaced without asking"

        click(xdotool, replace[0])  # "Replace"
        _, err = run.process.communicate(timeout=20)
        assert run.process.returncode == 0, err.decode()
    finally:
        run.stop()
    saved = read_amc(earlier, skeleton).frames
    original = read_amc(amc, skeleton).frames
    assert np.abs(saved[0] - original[0]).max() > 1e-3, "the key was not saved"
    assert amc.read_bytes() == opened  # the opened file is never written
