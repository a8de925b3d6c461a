"""Tests of `ikviewer solve --goals`: the exact JSON, exit status, saving, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO_ROOT, mocap_file

from ikviewer.cli import main
from ikviewer.formats.amc import read_amc
from ikviewer.formats.asf import read_asf
from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.kinematics.rotations import rotation_log
from ikviewer.model import Pose

DEFAULT_ASF = REPO_ROOT / "assets" / "default.asf"
PROBLEM_KEYS = {"reached", "iterations", "seconds", "engine", "moving_bones", "goals",
                "pose"}
GOAL_KEYS = {"bone", "kind", "position_error", "orientation_error_deg", "reached"}


def _posed(seed: int) -> tuple:
    """The built-in skeleton, a random pose within its limits (root at rest) and its FK."""
    skeleton = read_asf(DEFAULT_ASF)
    rng = np.random.default_rng(seed)
    limits = skeleton.limits()
    low = np.maximum(limits[:, 0], -0.6)
    high = np.minimum(limits[:, 1], 0.6)
    values = np.where(skeleton.rotation_mask(), rng.uniform(low, high), 0.0)
    values[:6] = 0.0
    for leg in ("lfemur", "ltibia", "lfoot", "rfemur", "rtibia", "rfoot", "ltoes", "rtoes"):
        values[skeleton.dof_slice(skeleton.index(leg))] = 0.0  # feet where the rest has them
    return skeleton, values, forward_kinematics(skeleton, values)


def _run(tmp_path: Path, data: object, *extra: str, capsys) -> tuple[int, object]:
    goals = tmp_path / "goals.json"
    goals.write_text(json.dumps(data))
    status = main(["solve", str(DEFAULT_ASF), "--goals", str(goals), "--json", *extra])
    out = capsys.readouterr().out
    return status, (json.loads(out) if out.strip() else None)


def test_feasible_problem_reached_with_exact_output_form(tmp_path, capsys):
    """Both hands' positions, one hand's orientation, both feet pinned, posture on: exit 0,
    the output has exactly the documented keys, and plain FK of the printed pose puts every
    goal where asked (pins where the rest pose has them)."""
    skeleton, values, fk = _posed(3)
    rhand, lhand = skeleton.index("rhand"), skeleton.index("lhand")
    data = {"goals": [
        {"bone": "rhand", "position": fk.end_world[rhand].tolist()},
        {"bone": "lhand", "position": fk.end_world[lhand].tolist(),
         "orientation": fk.rotation_bone_to_world[lhand].tolist(), "weight": 1.0},
        {"bone": "lfoot", "pin": "pose"},
        {"bone": "rfoot", "pin": "position"}],
        "posture": {"weight": 0.1, "reference": "rest"}, "fixed": ["head"], "root": "auto"}
    status, out = _run(tmp_path, data, capsys=capsys)
    assert status == 0 and set(out) == PROBLEM_KEYS and out["reached"] is True
    assert [g["kind"] for g in out["goals"]] == ["position", "pose", "pin", "pin"]
    for goal in out["goals"]:
        assert set(goal) == GOAL_KEYS and goal["reached"] is True
    assert out["goals"][0]["orientation_error_deg"] is None
    assert out["goals"][3]["orientation_error_deg"] is None
    assert "head" not in out["moving_bones"] and "root" in out["moving_bones"]
    pose = Pose.from_file_units(skeleton, out["pose"], angle_unit="deg")
    solved = forward_kinematics(skeleton, pose.values)
    rest = forward_kinematics(skeleton, np.zeros(skeleton.n_dofs))
    assert np.linalg.norm(solved.end_world[rhand] - fk.end_world[rhand]) <= 1e-3
    assert np.linalg.norm(solved.end_world[lhand] - fk.end_world[lhand]) <= 1e-3
    turn = rotation_log(fk.rotation_bone_to_world[lhand] @ solved.rotation_bone_to_world[lhand].T)
    assert np.degrees(np.linalg.norm(turn)) <= 0.1
    for foot in ("lfoot", "rfoot"):
        i = skeleton.index(foot)
        assert np.linalg.norm(solved.end_world[i] - rest.end_world[i]) <= 1e-3
    head = skeleton.dof_slice(skeleton.index("head"))
    assert np.all(pose.values[head] == 0.0)  # fixed: untouched


def test_list_of_problems_gives_a_list_and_saves_one_frame_each(tmp_path, capsys):
    """A list of problems prints a list; --save-amc writes one frame per problem, numbered
    from 1, whose values are the printed poses."""
    skeleton, values, fk = _posed(5)
    problems = [{"goals": [{"bone": "rhand", "position": fk.end_world[skeleton.index(b)]
                            .tolist()}]} for b in ("rhand", "rwrist")]
    out_amc = tmp_path / "out.amc"
    status, out = _run(tmp_path, problems, "--save-amc", str(out_amc), capsys=capsys)
    assert isinstance(out, list) and len(out) == 2 and status in (0, 1)
    motion = read_amc(out_amc, skeleton)
    assert motion.frame_numbers.tolist() == [1, 2]
    for k, record in enumerate(out):
        pose = Pose.from_file_units(skeleton, record["pose"], angle_unit="deg")
        np.testing.assert_allclose(motion.frames[k], pose.values, atol=1e-9)


def test_unreachable_goal_exits_1(tmp_path, capsys):
    """A target far out of reach: reached false, exit 1, the error reported."""
    status, out = _run(tmp_path, {"goals": [{"bone": "rhand", "position": [500, 0, 0]}]},
                       capsys=capsys)
    assert status == 1 and out["reached"] is False
    assert out["goals"][0]["reached"] is False and out["goals"][0]["position_error"] > 400


@pytest.mark.parametrize(("data", "words"), [
    ({"goals": [{"bone": "nosuch", "position": [0, 1, 2]}]}, ["problem 0", "nosuch"]),
    ({"goals": [{"bone": "lhand", "orientation": [[1, 0, 0], [0, 1, 0], [0, 0, 2]]}]},
     ["problem 0", "goals[0].orientation", "not a rotation"]),
    ({"goals": [{"bone": "lhand", "orientation": [[-1, 0, 0], [0, 1, 0], [0, 0, 1]]}]},
     ["goals[0].orientation", "determinant"]),
    ({"goals": [{"bone": "lhand", "position": [1, 2, 3], "pin": "pose"}]},
     ["goals[0]", "contradictory"]),
    ({"goals": [{"bone": "lhand", "pin": "pose"}, {"bone": "lhand", "position": [1, 2, 3]}]},
     ["problem 0", "same bone"]),
    ({"goals": [{"bone": "rhand", "position": [1, 2, 3]}], "fixed": ["rclavicle", "rhumerus",
     "rradius", "rwrist", "rhand", "thorax", "upperback", "lowerback"]},
     ["problem 0", "nothing can move"]),
    ({"goals": [{"bone": "rhand", "position": [1e13, 0, 0]}]}, ["goals[0].position[0]",
                                                               "out of range"]),
    ([{"goals": [{"bone": "rhand", "position": [1, 2, 3]}]}, {"goals": [{"bone": "rhand",
     "position": [1, 2]}]}], ["problem 1", "goals[0].position"]),
    ({"goals": []}, ["problem 0", "goals"]),
    ({"goals": [{"bone": "rhand", "position": [1, 2, 3]}], "root": "floating"},
     ["problem 0", "root"]),
    ({"goals": [{"bone": "rhand", "position": [1, 2, 3], "speed": 2}]}, ["unknown field"]),
])
def test_bad_goals_exit_2_naming_problem_and_field(tmp_path, capsys, data, words):
    """Each kind of bad input exits 2 with a message naming the problem index and field."""
    goals = tmp_path / "goals.json"
    goals.write_text(json.dumps(data))
    status = main(["solve", str(DEFAULT_ASF), "--goals", str(goals), "--json"])
    err = capsys.readouterr().err
    assert status == 2
    for word in words:
        assert word in err, err


def test_nan_and_malformed_json_exit_2(tmp_path, capsys):
    """NaN in the file and broken JSON exit 2 with a one-line message, no traceback."""
    goals = tmp_path / "goals.json"
    goals.write_text('{"goals": [{"bone": "rhand", "position": [NaN, 0, 0]}]}')
    assert main(["solve", "--goals", str(goals), "--json"]) == 2
    assert "not a finite number" in capsys.readouterr().err
    goals.write_text('{"goals": [')
    assert main(["solve", "--goals", str(goals), "--json"]) == 2
    err = capsys.readouterr().err
    assert "not valid JSON" in err and "Traceback" not in err


def test_goals_and_chain_options_do_not_mix(tmp_path, capsys):
    """--goals with --start is refused; the chain form still needs --start and --end."""
    goals = tmp_path / "goals.json"
    goals.write_text(json.dumps({"goals": [{"bone": "rhand", "position": [1, 2, 3]}]}))
    assert main(["solve", "--goals", str(goals), "--start", "rclavicle"]) == 2
    assert "--start" in capsys.readouterr().err
    assert main(["solve", "--end", "rhand", "--target", "1", "2", "3"]) == 2
    assert "--start" in capsys.readouterr().err


def test_inputs_are_never_overwritten(tmp_path, capsys):
    """--save-amc onto the goals file itself is refused (exit 2) and the file is intact."""
    goals = tmp_path / "goals.amc"
    text = json.dumps({"goals": [{"bone": "rhand", "position": [1, 2, 3]}]})
    goals.write_text(text)
    assert main(["solve", str(DEFAULT_ASF), "--goals", str(goals), "--save-amc",
                 str(goals)]) == 2
    assert goals.read_text() == text


def test_cmu_full_body_pins_hold(tmp_path, capsys):
    """CMU 02 frame 1 of 02_01: a hand target near where it is, feet pinned: reached, and
    plain FK shows both feet within epsilon of frame 1's."""
    asf, amc = mocap_file("02.asf"), mocap_file("02_01.amc")
    skeleton = read_asf(asf)
    start = read_amc(amc, skeleton).frames[0]
    fk = forward_kinematics(skeleton, start)
    target = fk.end_world[skeleton.index("rhand")] + np.array([1.0, 1.5, -1.0])
    goals = tmp_path / "goals.json"
    goals.write_text(json.dumps({"goals": [
        {"bone": "rhand", "position": target.tolist()}, {"bone": "lfoot", "pin": "pose"},
        {"bone": "rfoot", "pin": "position"}]}))
    status = main(["solve", str(asf), "--motion", str(amc), "--frame", "1", "--goals",
                   str(goals), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert status == 0
    solved = forward_kinematics(skeleton, Pose.from_file_units(skeleton, out["pose"],
                                                               angle_unit="deg").values)
    for foot in ("lfoot", "rfoot"):
        i = skeleton.index(foot)
        assert np.linalg.norm(solved.end_world[i] - fk.end_world[i]) <= 1e-3
