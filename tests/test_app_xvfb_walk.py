"""Window tests of issue 22 defects 4 and 6 under Xvfb with real X input, on the CMU walk
(07-walk.asf + 07_05-walk.amc, copied into the test's folder): both feet pinned, frame 100
typed into the timeline's slider, the left hand's ball dragged 5.4 units up (the issue's
edit) and let go: a key whose goals pin both feet.

- Defect 4: "Detect foot plants" then plants the feet around the key (no plant of a foot
  the key pins inside the key's window), says so in plain words in the Plants section, and
  shows no error (it used to refuse everything with "plant 0: contradicts key 0.goals[3]").
- Defect 6: the clip saved with Ctrl+S is smooth in time inside the key's window: the
  largest frame-to-frame step of a rotation DOF differs from the original's by at most
  STEP_CHANGE_MAX_DEG, no frame is off its neighbours by more than POP_MAX_DEG, and the
  root turns at most ROOT_TURN_MAX_DEG at the key (computed here from the two files).
"""

from __future__ import annotations

import json
import math
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from test_app_xvfb import SIZE, Viewer, display, xdotool  # noqa: F401 (fixtures)
from test_app_xvfb_save import _wait_until
from xvfb import centre, click, ctrl_click_and_type, wait_widget

pytestmark = [pytest.mark.gui, pytest.mark.slow]

KEY_FRAME = 100
LIFT_UNITS = 5.4  # the edit: the left hand raised 5.4 units (30 cm) up the world
# The bounds, which main meets on this edit (measured here: step change 0.89
# degrees, pop 0.52, root turn 0 with the key's fitted 89-frame fades; 1.44 degrees of step
# change and 1.2 of root turn with the earlier fixed 30-frame fade): a DOF that changes by A
# degrees over a fade of W frames steps by at least 1.5 A / W a frame more than the
# original (the smoothstep's steepest slope), so the window must fit the edit.
STEP_CHANGE_MAX_DEG = 1.0
POP_MAX_DEG = 1.0
ROOT_TURN_MAX_DEG = 0.5  # the pinned feet and the hand need no turn of the root
SCENE_PX = (SIZE[0] - 420, SIZE[1] - 200)


def _drag_up_until_lifted(run: Viewer, xdotool, start: tuple[float, float],  # noqa: F811
                          start_world: np.ndarray, goal: int) -> None:
    """Press on the ball at `start`, move up a few pixels at a time, watching the trace, until
    the goal's target is LIFT_UNITS above `start_world` (as a user watches the hand), then
    let go."""
    x, y = round(start[0]), round(start[1])
    xdotool("mousemove", x, y)
    time.sleep(0.2)
    xdotool("mousedown", 1)
    time.sleep(0.1)
    try:
        for _ in range(200):
            record = run.records()[-1]
            target = record["goals"][goal]["target"]
            if record["dragging"] and target[1] - start_world[1] >= LIFT_UNITS:
                break
            y -= 2
            xdotool("mousemove", x, y)
            time.sleep(0.05)
            frame = record["frame"]
            run.wait_for(lambda r, f=frame: r["frame"] > f + 1, after=len(run.records()) - 1,
                         timeout_s=5.0)
        time.sleep(0.2)
    finally:
        xdotool("mouseup", 1)


def _open_walk_and_key_the_left_hand(display: str, tmp_path: Path, xdotool, mocap  # noqa: F811
                                     ) -> tuple[Viewer, dict, Path, Path]:
    """The walk with the left hand reaching and both feet pinned, keyed at KEY_FRAME by a
    real drag. Returns the viewer, the keyed record, and the copied ASF and AMC."""
    from ikviewer.viewer.document import Document

    asf = Path(shutil.copy(mocap.file("07-walk.asf"), tmp_path))
    amc = Path(shutil.copy(mocap.file("07_05-walk.amc"), tmp_path))
    document = Document.open(asf, motion=amc)
    hand = document.fk().end_world[document.skeleton.index("lhand")].tolist()
    goals = tmp_path / "goals.json"
    goals.write_text(json.dumps({"goals": [
        {"bone": "lhand", "position": hand}, {"bone": "lfoot", "pin": "pose"},
        {"bone": "rfoot", "pin": "pose"}], "posture": {"weight": 0.1}}))
    run = Viewer(display, tmp_path / "t.jsonl", str(asf), "--motion", str(amc), "--goals",
                 str(goals))
    run.wait_frames(10)
    slider = wait_widget(run, "timeline: frame")
    ctrl_click_and_type(xdotool, centre(slider), str(KEY_FRAME))
    at_frame = run.wait_for(lambda r: r["clip_frame"] == KEY_FRAME and r["state"] != "moving",
                            after=len(run.records()) - 1)[-1]
    assert at_frame["clip_frame"] == KEY_FRAME, "typing the frame did not go there"
    assert [g["kind"] for g in at_frame["goals"]] == ["position", "pin", "pin"]
    _drag_up_until_lifted(run, xdotool, at_frame["goals"][0]["screen"],
                          np.array(at_frame["goals"][0]["target"]), 0)
    records = run.wait_for(lambda r: r["edit"]["keys"] and not r["dragging"]
                           and r["state"] != "moving", after=len(run.records()) - 1,
                           timeout_s=60.0)
    keyed = records[-1]
    keys = keyed["edit"]["keys"]
    assert len(keys) == 1 and keys[0]["frame"] == KEY_FRAME, keys
    assert {"lhand", "lfoot", "rfoot"} <= set(keys[0]["bones"]), keys
    lifted = np.array(keyed["goals"][0]["target"]) - np.array(at_frame["goals"][0]["target"])
    assert LIFT_UNITS <= lifted[1] < LIFT_UNITS + 0.5, f"the hand moved {lifted}"
    return run, keyed, asf, amc


def test_plants_detected_around_a_key_that_pins_the_feet(
        display: str, tmp_path: Path, xdotool, mocap, monkeypatch) -> None:  # noqa: F811
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    run, keyed, _, _ = _open_walk_and_key_the_left_hand(display, tmp_path, xdotool, mocap)
    try:
        key = keyed["edit"]["keys"][0]
        window = (key["frame"] - key["before"], key["frame"] + key["after"])
        click(xdotool, centre(wait_widget(run, "section: Plants")))
        click(xdotool, centre(wait_widget(run, "Detect foot plants")))
        records = run.wait_for(lambda r: r["edit"]["plants"] and r["state"] != "moving",
                               after=len(run.records()) - 1, timeout_s=60.0)
        time.sleep(0.5)
        detected = run.records()[-1]
        edit = detected["edit"]
        assert detected["error"] == "", detected["error"]
        assert edit["plants"], f"no plants detected: {records[-1]['edit']}"
        assert detected["undo_depth"] == keyed["undo_depth"] + 1, "not one undo step"
        assert edit["keys"] == keyed["edit"]["keys"], "the key changed"
        assert {p["bone"] for p in edit["plants"]} == {"lfoot", "rfoot"}, edit["plants"]
        for plant in edit["plants"]:  # the key's pins hold the feet inside its window
            assert plant["last"] < window[0] or plant["first"] > window[1], (plant, window)
        note = edit["plants_note"]
        assert "key" in note and str(KEY_FRAME) in note, note
        assert "lfoot" in note or "rfoot" in note, note
        for internal in ("goals[", "contradicts", "0.goals"):
            assert internal not in note, note
    finally:
        run.stop()


def test_a_hand_key_with_both_feet_pinned_is_smooth_in_its_window(
        display: str, tmp_path: Path, xdotool, mocap, monkeypatch) -> None:  # noqa: F811
    from ikviewer.formats.amc import read_amc
    from ikviewer.kinematics.fk import forward_kinematics
    from ikviewer.viewer.document import Document

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    run, keyed, asf, amc = _open_walk_and_key_the_left_hand(display, tmp_path, xdotool, mocap)
    saved = tmp_path / "07_05-walk_edited.amc"  # the File section's default save path
    try:
        xdotool("mousemove", *SCENE_PX)
        time.sleep(0.2)
        xdotool("key", "ctrl+s")
        assert _wait_until(saved.is_file, 30.0), "Ctrl+S wrote no clip"
    finally:
        run.stop()
    skeleton = Document.open(asf, motion=amc).skeleton
    original = read_amc(amc, skeleton)
    edited = read_amc(saved, skeleton).frames
    key = keyed["edit"]["keys"][0]
    rows = np.flatnonzero((original.frame_numbers >= key["frame"] - key["before"])
                          & (original.frame_numbers <= key["frame"] + key["after"]))
    rotations = skeleton.rotation_mask()
    change = (edited - original.frames)[rows][:, rotations]
    assert np.abs(change).max() > math.radians(2.0), "the key changed nothing"
    steps = np.abs(np.diff(change, axis=0))
    step_change_deg = math.degrees(float(steps.max()))
    pop_deg = math.degrees(float(np.abs(change[1:-1] - 0.5 * (change[:-2] + change[2:])).max()))
    assert step_change_deg <= STEP_CHANGE_MAX_DEG, f"step change {step_change_deg:.2f} deg"
    assert pop_deg <= POP_MAX_DEG, f"a frame {pop_deg:.2f} deg off its neighbours"
    row = int(np.flatnonzero(original.frame_numbers == key["frame"])[0])
    root = skeleton.index(skeleton.bones[0].name)
    turn = [forward_kinematics(skeleton, values[row]).rotation_bone_to_world[root]
            for values in (original.frames, edited)]
    cosine = (np.trace(turn[1] @ turn[0].T) - 1.0) / 2.0
    root_turn_deg = math.degrees(math.acos(float(np.clip(cosine, -1.0, 1.0))))
    assert root_turn_deg <= ROOT_TURN_MAX_DEG, f"the root turned {root_turn_deg:.2f} deg"
    outside = np.setdiff1d(np.arange(len(edited)), rows)
    assert np.abs(edited[outside] - original.frames[outside]).max() < 1e-5  # AMC's 6 decimals
