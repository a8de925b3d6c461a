"""Window test of issue 22 defect 9 under Xvfb with real X input: a copy of the CMU walk cut
off in the middle of a frame, opened from the window (File section, "Open motion...", the
path typed into the file chooser), offers to open its complete frames with their count
(counted here from the file's text); accepting opens exactly those frames (the last frame
reached by Shift+Right is the last complete one) and the cut file is left as it was."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from test_app_xvfb import SIZE, Viewer, display, xdotool  # noqa: F401 (fixtures)
from xvfb import centre, click, replace_text, wait_widget, window

pytestmark = pytest.mark.gui

CUT_FRAME = 200  # the file is cut inside this frame's block


def _cut_walk(source: Path, folder: Path) -> tuple[Path, int]:
    """The walk cut a few characters into the 10th line of frame CUT_FRAME; the number of
    complete frames before the cut (blocks with every line frame 1 has)."""
    lines = source.read_text().splitlines(keepends=True)
    starts = [i for i, line in enumerate(lines) if line.strip().isdigit()]
    per_frame = starts[1] - starts[0]  # the frame number's line and its bone lines
    block = starts[[int(lines[i]) for i in starts].index(CUT_FRAME)]
    kept = "".join(lines[:block + 10]) + lines[block + 10][:5]
    cut = folder / "walk_cut.amc"
    cut.write_text(kept)
    complete = sum(1 for i in starts if i + per_frame <= block)
    return cut, complete


def test_a_cut_amc_opened_from_the_window_offers_its_complete_frames(
        display: str, tmp_path: Path, xdotool, mocap, monkeypatch) -> None:  # noqa: F811
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    asf = mocap.file("07-walk.asf")
    cut, complete = _cut_walk(mocap.file("07_05-walk.amc"), tmp_path)
    assert complete == CUT_FRAME - 1
    cut_bytes = cut.read_bytes()
    run = Viewer(display, tmp_path / "t.jsonl", str(asf))
    try:
        start = run.wait_frames(10)[-1]
        assert start["clip_frame"] is None  # the skeleton alone
        click(xdotool, centre(wait_widget(run, "Open motion...")))
        field = wait_widget(run, "browser: path")
        click(xdotool, centre(field))
        time.sleep(0.3)
        replace_text(xdotool, str(cut))
        label = f"cut short: Open {complete} complete frames"
        offer = wait_widget(run, label, timeout_s=20.0)
        record = run.records()[-1]
        assert window(record, "File cut short") is not None, record["windows"]
        assert record["clip_frame"] is None, "the cut file opened without asking"
        click(xdotool, centre(offer))
        opened = run.wait_for(lambda r: r["clip_frame"] == 1
                              and window(r, "File cut short") is None,
                              after=len(run.records()) - 1, timeout_s=20.0)[-1]
        assert opened["clip_frame"] == 1 and opened["error"] == ""
        assert window(opened, "File cut short") is None, "the offer stayed open"
        xdotool("mousemove", SIZE[0] - 420, SIZE[1] - 200)  # over the scene
        time.sleep(0.2)
        xdotool("key", "shift+Right")
        last = run.wait_for(lambda r: r["clip_frame"] not in (None, 1),
                            after=len(run.records()) - 1)[-1]
        assert last["clip_frame"] == complete, "not the complete frames before the cut"
    finally:
        run.stop()
    assert cut.read_bytes() == cut_bytes  # the opened file is never written
