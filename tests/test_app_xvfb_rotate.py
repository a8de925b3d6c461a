"""Window test of issue 22 defect 2's rotation edits under Xvfb with real X input, on a clip:
the gizmo turned at frame 1 and a world angle typed at the last frame each become a key with
its fade window and one undo step, and both reach the recovery file; after kill -9 and a
restart, "Restore" brings both back (the saved clip then holds the hand at the rotations the
trace showed, by FK of the file, over each key's window).

Everything is aimed from what `--trace` reports: the ball's screen position (right-click it),
the context menu's items, the gizmo's ring grab points and the Goals section's angle field."""

from __future__ import annotations

import json
import math
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from test_app_xvfb import SIZE, Viewer, _long_clip, display, xdotool  # noqa: F401 (fixtures)
from test_app_xvfb_save import _recovery_files, _wait_until
from xvfb import centre, click, ctrl_click_and_type, drag, wait_widget

pytestmark = [pytest.mark.gui, pytest.mark.slow]

TYPED_X_DEG = 30.0
SCENE_PX = (SIZE[0] - 420, SIZE[1] - 200)  # over the scene, off the panels and handles


def _rotation_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    cosine = (np.trace(np.asarray(a) @ np.asarray(b).T) - 1.0) / 2.0
    return math.degrees(math.acos(float(np.clip(cosine, -1.0, 1.0))))


def _settled(run: Viewer, depth: int, keys: int) -> dict:
    """The first record after now with `depth` undo steps, `keys` keys and nothing moving."""
    records = run.wait_for(
        lambda r: r["undo_depth"] == depth and r["edit"] is not None
        and len(r["edit"]["keys"]) == keys and not r["dragging"] and r["state"] != "moving"
        and (r["gizmo"] is None or not r["gizmo"]["dragging"]),
        after=len(run.records()) - 1, timeout_s=30.0)
    last = records[-1]
    assert last["undo_depth"] == depth, f"undo depth {last['undo_depth']}, wanted {depth}"
    assert len(last["edit"]["keys"]) == keys, last["edit"]
    return last


def test_a_gizmo_turn_and_a_typed_angle_on_a_clip_are_keys_that_survive_kill_9(
        display: str, tmp_path: Path, xdotool, monkeypatch) -> None:  # noqa: F811
    from ikviewer.formats.amc import read_amc
    from ikviewer.kinematics.fk import forward_kinematics
    from ikviewer.kinematics.rotations import matrix_to_euler
    from ikviewer.resources import default_skeleton_path
    from ikviewer.viewer.document import Document

    cache = tmp_path / "cache"
    monkeypatch.setenv("XDG_CACHE_HOME", str(cache))
    amc = _long_clip(tmp_path)
    args = (str(default_skeleton_path()), "--motion", str(amc))
    skeleton = Document.open().skeleton
    hand = skeleton.index("rhand")

    run = Viewer(display, tmp_path / "t.jsonl", *args)
    try:
        start = run.wait_frames(10)[-1]
        assert start["clip_frame"] == 1 and start["edit"] == {"keys": [], "plants": [],
                                                               "plants_note": ""}
        # Right-click the ball on the hand: its menu holds the hand's own items.
        click(xdotool, tuple(round(v) for v in start["target_screen"]), button=3)
        click(xdotool, centre(wait_widget(run, "menu: Orient this bone")))
        records = run.wait_for(lambda r: r["gizmo"] is not None and r["gizmo"]["grab"]["x"],
                               after=len(run.records()) - 1)
        oriented = records[-1]
        gizmo = oriented["gizmo"]
        assert gizmo is not None, "no gizmo after Orient this bone"
        goal = gizmo["goal"]
        assert oriented["goals"][goal]["bone"] == "rhand"
        assert oriented["goals"][goal]["kind"] == "orientation"
        depth = oriented["undo_depth"]
        before = np.array(oriented["goals"][goal]["rotation"])

        # Turn the X ring: a rotation about world X, one undo step, a key at frame 1.
        x, y = gizmo["grab"]["x"]
        drag(xdotool, (x, y), (x + 30, y + 30), steps=10)
        turned = _settled(run, depth + 1, 1)
        rotation_1 = np.array(turned["goals"][goal]["rotation"])
        change = rotation_1 @ before.T
        angle = _rotation_angle_deg(rotation_1, before)
        assert angle > 5.0, f"the gizmo turned {angle:.2f} degrees"
        axis = np.array([change[2, 1] - change[1, 2], change[0, 2] - change[2, 0],
                         change[1, 0] - change[0, 1]])
        assert abs(axis[0]) / np.linalg.norm(axis) > 0.999, f"not about world X: {axis}"
        key = turned["edit"]["keys"][0]
        assert key["frame"] == 1 and "rhand" in key["bones"] and key["after"] > 0, key

        # The last frame (Shift+Right over the scene), then type X into the Goals section.
        xdotool("mousemove", *SCENE_PX)
        time.sleep(0.2)
        xdotool("key", "shift+Right")
        last_frame = run.wait_for(lambda r: r["clip_frame"] == 240,
                                  after=len(run.records()) - 1)[-1]
        assert last_frame["clip_frame"] == 240
        field = wait_widget(run, f"goal {goal} rotation")
        # (the X third of the three fields)
        ctrl_click_and_type(xdotool, centre(field, 1.0 / 6.0), f"{TYPED_X_DEG:g}")
        typed = _settled(run, depth + 2, 2)
        rotation_2 = np.array(typed["goals"][goal]["rotation"])
        assert math.degrees(matrix_to_euler(rotation_2, "XYZ")[0]) == pytest.approx(
            TYPED_X_DEG, abs=0.05)
        keys = typed["edit"]["keys"]
        assert [k["frame"] for k in keys] == [1, 240] and keys[1]["before"] > 0, keys
        assert typed["clip_frame"] == 240

        def recovered_keys() -> list:
            files = _recovery_files(cache)
            if len(files) != 1:
                return []
            return json.loads(files[0].read_text())["edit"]["keys"]
        assert _wait_until(lambda: [k["frame"] for k in recovered_keys()] == [1, 240], 8.0), \
            f"the recovery file does not hold both keys: {recovered_keys()}"
    finally:
        if run.process.poll() is None:
            run.process.send_signal(signal.SIGKILL)  # a crash
            run.process.wait(timeout=10)

    again = Viewer(display, tmp_path / "t2.jsonl", *args)
    try:
        opened = again.wait_frames(10)[-1]
        assert opened["undo_depth"] == 0 and opened["edit"]["keys"] == []
        click(xdotool, centre(wait_widget(again, "recovery: Restore")))
        restored = again.wait_for(lambda r: r["undo_depth"] == 1,
                                  after=len(again.records()) - 1)[-1]
        assert restored["undo_depth"] == 1, "Restore made no undo step"
        assert [k["frame"] for k in restored["edit"]["keys"]] == [1, 240]
        saved = tmp_path / "long_edited.amc"
        xdotool("mousemove", *SCENE_PX)
        time.sleep(0.2)
        xdotool("key", "ctrl+s")
        assert _wait_until(saved.is_file, 15.0), "Ctrl+S wrote no clip"
    finally:
        again.stop()

    values = read_amc(saved, skeleton).frames
    original = read_amc(amc, skeleton).frames
    for row, rotation in ((0, rotation_1), (239, rotation_2)):
        held = forward_kinematics(skeleton, values[row]).rotation_bone_to_world[hand]
        assert _rotation_angle_deg(held, rotation) < 1.0, f"row {row}: the key is not held"
    changed = np.flatnonzero(np.abs(values - original).max(axis=1) > 1e-6)
    assert {0, 1, 238, 239} <= set(changed.tolist()), "a key without its fade window"
    assert not set(changed.tolist()) & set(range(60, 180)), "frames outside both windows moved"
