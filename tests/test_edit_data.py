"""Tests for ikviewer.edit.data and .resolve: EDITS.json, blend weights, contradictions."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ikviewer.edit.data import Edit, Key, KeyGoal, Plant, edit_from_json, edit_to_json, read_edit
from ikviewer.edit.resolve import plant_dofs, resolve, smoothstep
from ikviewer.errors import UsageError
from ikviewer.formats import load
from ikviewer.formats.clips import Clip
from ikviewer.kinematics.rotations import rotation_exp, rotation_log
from ikviewer.resources import default_skeleton_path

EXAMPLE = {
    "keys": [{"frame": 20, "before": 5, "after": 3,
              "goals": [{"bone": "rhand", "position": [1.0, 2.0, 3.0]},
                        {"bone": "lfoot", "pin": "pose"}]}],
    "plants": [{"bone": "rfoot", "frames": [30, 40], "blend": 4}],
}


def _clip(n_frames: int = 60, first: int = 1) -> Clip:
    skeleton = load(default_skeleton_path()).skeleton
    values = np.zeros((n_frames, skeleton.n_dofs))
    return Clip(skeleton, values, np.arange(first, first + n_frames))


def test_edit_json_round_trips() -> None:
    """edit_to_json(edit_from_json(x)) gives x back (with defaults filled)."""
    edit = edit_from_json(EXAMPLE)
    assert edit.keys[0].goals[1] == KeyGoal("lfoot", pin="pose")
    assert edit.plants[0] == Plant("rfoot", 30, 40, 4)
    assert edit_from_json(edit_to_json(edit)) == edit


@pytest.mark.parametrize(("change", "message"), [
    (lambda d: d["keys"][0].pop("frame"), r"key 0\.frame: missing"),
    (lambda d: d["keys"][0].update(before=-1), r"key 0\.before: must be at least 0"),
    (lambda d: d["keys"][0]["goals"][0].update(position=[1, 2]), r"key 0\.goals\[0\]\.position"),
    (lambda d: d["keys"][0]["goals"][0].update(pin="pose"), r"key 0\.goals\[0\]: a pin"),
    (lambda d: d["keys"][0]["goals"][1].update(pin="both"), r"key 0\.goals\[1\]\.pin"),
    (lambda d: d["keys"][0]["goals"][0].update(orientation=[[1, 0, 0], [0, 1, 0], [0, 0, -1]]),
     r"key 0\.goals\[0\]\.orientation: not a rotation"),
    (lambda d: d["keys"][0].update(goals=[]), r"key 0\.goals"),
    (lambda d: d["plants"][0].update(frames=[40, 30]), r"plant 0\.frames: last frame 30"),
    (lambda d: d["plants"][0].update(blend=1.5), r"plant 0\.blend"),
    (lambda d: d["plants"][0].update(speed=1), r"plant 0: unknown field 'speed'"),
    (lambda d: d.update(extra=1), r"unknown field 'extra'"),
])
def test_malformed_edits_name_the_item_and_field(change, message: str) -> None:
    """Every malformed field is a UsageError naming the key or plant index and the field."""
    data = json.loads(json.dumps(EXAMPLE))
    change(data)
    with pytest.raises(UsageError, match=message):
        edit_from_json(data)


def test_read_edit_reports_bad_json_with_its_line(tmp_path: Path) -> None:
    """Invalid JSON names the file and line; NaN is refused."""
    path = tmp_path / "e.json"
    path.write_text('{"keys": [\n  oops]}')
    with pytest.raises(UsageError, match=r"e\.json:2: not valid JSON"):
        read_edit(str(path))
    path.write_text('{"plants": [{"bone": "x", "frames": [1, NaN]}]}')
    with pytest.raises(UsageError, match="NaN is not a finite number"):
        read_edit(str(path))


def test_key_window_weights_follow_the_smoothstep() -> None:
    """w = smoothstep over before/after, 1 at the key, rows with w = 0 left out."""
    clip = _clip()
    edit = Edit(keys=(Key(20, 5, 3, (KeyGoal("rhand", position=(0, 0, 0)),)),))
    act = resolve(edit, clip).keys[0]
    assert act.rows.tolist() == list(range(15, 22))  # frames 16..22 (rows 15..21)
    before = smoothstep((np.arange(15, 19) - 14) / 5)
    after = smoothstep((22 - np.arange(20, 22)) / 3)
    assert np.allclose(act.weight, np.concatenate([before, [1.0], after]))
    assert smoothstep(np.array([0.0, 0.5, 1.0])).tolist() == [0.0, 0.5, 1.0]


def test_windows_past_the_ends_are_cut_with_a_note() -> None:
    """A window running past the clip is cut there and a note says so."""
    clip = _clip(30, first=10)
    edit = Edit(keys=(Key(12, 10, 40, (KeyGoal("rhand", position=(0, 0, 0)),)),),
                plants=(Plant("lfoot", 36, 39, 10),))
    resolved = resolve(edit, clip)
    assert resolved.keys[0].rows[0] == 0 and resolved.keys[0].rows[-1] == 29
    assert resolved.plants[0].rows[-1] == 29 and resolved.plants[0].hold_row == 27
    assert any("key 0: window cut at the clip's first frame 10" in n for n in resolved.notes)
    assert any("plant 0: window cut at the clip's last frame 39" in n for n in resolved.notes)


@pytest.mark.parametrize(("edit", "message"), [
    (Edit(keys=(Key(99, 1, 1, (KeyGoal("rhand", position=(0, 0, 0)),)),)),
     r"key 0\.frame: frame 99 does not exist"),
    (Edit(keys=(Key(5, 1, 1, (KeyGoal("nose", position=(0, 0, 0)),)),)),
     r"key 0\.goals\[0\]\.bone: no bone named 'nose'"),
    (Edit(plants=(Plant("root", 5, 9),)), r"plant 0\.bone: 'root' has no rotation DOFs"),
    (Edit(plants=(Plant("lfoot", 5, 90),)), r"plant 0\.frames\[1\]: frame 90"),
    (Edit(keys=(Key(20, 5, 5, (KeyGoal("lfoot", position=(0, 0, 0)),)),),
          plants=(Plant("lfoot", 14, 18, 2),)),
     r"plant 0: contradicts key 0\.goals\[0\]: both act on bone 'lfoot' in frames 16\.\.19"),
    (Edit(plants=(Plant("lfoot", 10, 14, 2), Plant("lfoot", 16, 20, 2))),
     r"plant 1: contradicts plant 0"),
])
def test_bad_edits_against_the_clip_name_the_item(edit: Edit, message: str) -> None:
    """Missing frames and bones, nothing to move, contradictions: UsageError naming the item."""
    with pytest.raises(UsageError, match=message):
        resolve(edit, _clip())


def test_neighbouring_plants_that_do_not_share_a_frame_are_fine() -> None:
    """Two plants of one bone whose blends stop short of each other resolve."""
    edit = Edit(plants=(Plant("lfoot", 10, 14, 2), Plant("lfoot", 17, 20, 2)))
    resolved = resolve(edit, _clip())
    assert resolved.plants[0].rows[-1] < resolved.plants[1].rows[0]


def test_plant_moves_the_leg_not_the_root() -> None:
    """The plant's DOFs are the bone's and its ancestors' below the root."""
    clip = _clip()
    skeleton = clip.skeleton
    dofs = plant_dofs(clip, "lfoot")
    owners = {skeleton.bones[int(np.searchsorted(skeleton.dof_start, d, "right")) - 1].name
              for d in dofs}
    assert owners == {"lfoot", "ltibia", "lfemur"}


def test_rotation_log_and_exp_invert_each_other() -> None:
    """exp(log R) = R on random rotations, 180 degrees included."""
    rng = np.random.default_rng(3)
    vectors = rng.normal(size=(50, 3))
    vectors *= (rng.uniform(0, np.pi, 50) / np.linalg.norm(vectors, axis=1))[:, None]
    vectors[0] = [0.0, np.pi, 0.0]
    rotations = rotation_exp(vectors)
    assert np.allclose(rotation_exp(rotation_log(rotations)), rotations, atol=1e-9)
    assert np.allclose(rotation_log(rotations)[1:], vectors[1:], atol=1e-9)


def test_key_goals_read_as_goals_json_problems() -> None:
    """A key's goals, posture (with stiffness), fixed and root are GOALS.json's, round trip."""
    data = json.loads(json.dumps(EXAMPLE))
    data["keys"][0].update(posture={"weight": 0.2, "reference": "start",
                                    "stiffness": {"lowerback": 4.0}},
                           fixed=["head"], root="free")
    edit = edit_from_json(data)
    key = edit.keys[0]
    assert key.posture is not None and key.posture.reference == "start"
    assert key.posture.stiffness == (("lowerback", 4.0),)
    assert key.fixed == ("head",) and key.root == "free"
    assert edit_from_json(edit_to_json(edit)) == edit
    data["keys"][0]["goals"][0]["weight"] = 0
    with pytest.raises(UsageError, match=r"key 0\.goals\[0\]\.weight: must be > 0"):
        edit_from_json(data)


def test_pole_aim_and_com_key_goals_round_trip() -> None:
    """EDITS.json keys take pole, aim (with an axis) and com (with axes, no bone) goals as
    GOALS.json does, and edit_to_json writes them back the same."""
    from ikviewer.edit.data import edit_from_json, edit_to_json

    data = {"keys": [{"frame": 5, "before": 3, "after": 3, "goals": [
        {"bone": "rtibia", "pole": [1.0, 2.0, 3.0]},
        {"bone": "head", "aim": [4.0, 5.0, 6.0], "axis": [0.0, 0.0, 1.0], "weight": 2.0},
        {"com": [7.0, 0.0, 8.0], "axes": "xz"}]}], "plants": []}
    edit = edit_from_json(data)
    pole, aim, com = edit.keys[0].goals
    assert (pole.kind, aim.kind, com.kind) == ("pole", "aim", "com")
    assert pole.pole == (1.0, 2.0, 3.0) and aim.axis == (0.0, 0.0, 1.0) and aim.weight == 2.0
    assert com.com == (7.0, 0.0, 8.0) and com.axes == "xz" and com.bone == ""
    assert edit_from_json(edit_to_json(edit)) == edit
    assert edit_to_json(edit)["keys"][0]["goals"][2] == {"com": [7.0, 0.0, 8.0], "axes": "xz"}
