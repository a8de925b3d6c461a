"""GOALS.json messages (formats/goals_json.py): every bad input is refused in the README's
form ``PATH: problem K: FIELD: what``, which a script can parse."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from ikviewer.errors import GoalError
from ikviewer.formats import load
from ikviewer.formats.goals_json import read_goals_file
from ikviewer.resources import default_skeleton_path

# PATH: problem K: FIELD: message   (FIELD: name, name[i], name.name, ... )
FORM = re.compile(r"^(?P<path>.+?): problem (?P<problem>\d+): "
                  r"(?P<field>[A-Za-z_]\w*(?:\[\d+\]|\.[A-Za-z_]\w*)*): (?P<message>.+)$")
OK = '{"bone": "rhand", "position": [1, 2, 3]}'

CASES = [
    # (file text, problem, field, words in the message)
    ('{"goals": [{"bone": "rhand", "position": [NaN, 2, 3]}]}', 0, "goals[0].position[0]",
     "NaN is not a finite number"),
    (f'[{{"goals": [{OK}]}}, {{"goals": [{OK}, {{"bone": "lhand", "position": [1, 2, 3], '
     '"weight": Infinity}]}]', 1, "goals[1].weight", "Infinity is not a finite number"),
    (f'{{"goals": [{OK}], "posture": {{"weight": -Infinity}}}}', 0, "posture.weight",
     "-Infinity is not a finite number"),
    (f'{{"goals": [{OK}], "posture": {{"weight": 1, "stiffness": {{"rhand": NaN}}}}}}', 0,
     "posture.stiffness.rhand", "NaN is not a finite number"),
    ('{"goals": [{"bone": "rhand", "orientation": [[1, 0, 0], [0, 1, 0], [0, 0, NaN]]}]}', 0,
     "goals[0].orientation[2][2]", "NaN"),
    ('{"goals": [{"bone": NaN, "position": [1, 2, 3]}]}', 0, "goals[0].bone",
     "expected a bone name, got NaN"),
    (f'{{"goals": [{OK}], "root": NaN}}', 0, "root", "got NaN"),
    ('{"goals": [{"bone": "rhand", "position": [1, 2]}]}', 0, "goals[0].position",
     "3 numbers"),
    ('{"goals": [{"bone": "rhand", "position": [1e13, 2, 3]}]}', 0, "goals[0].position[0]",
     "out of range"),
    ('{"goals": [{"bone": "rhand", "position": [1, 2, 3], "weight": 0}]}', 0,
     "goals[0].weight", "must be > 0"),
    ('{"goals": [{"bone": "lhand", "orientation": [[1, 0, 0], [0, 1, 0], [0, 0, 2]]}]}', 0,
     "goals[0].orientation", "not a rotation"),
    ('{"goals": [{"bone": "rhand", "pin": "x"}]}', 0, "goals[0].pin", "must be"),
    ('{"goals": [{"bone": "rhand", "position": [1, 2, 3], "speed": 2}]}', 0, "goals[0]",
     "unknown field 'speed'"),
    ('{"goals": [{"bone": "rhand", "position": [1, 2, 3], "pin": "pose"}]}', 0, "goals[0]",
     "contradictory"),
    ('{"goals": []}', 0, "goals", "non-empty list"),
    (f'{{"goals": [{OK}], "fixed": "x"}}', 0, "fixed", "list of bone names"),
    (f'{{"goals": [{OK}], "root": "floating"}}', 0, "root", "must be"),
    (f'{{"goals": [{OK}], "posture": {{"weight": 1, "reference": "x"}}}}', 0,
     "posture.reference", "must be \"rest\" or \"start\""),
    (f'{{"goals": [{OK}], "posture": 3}}', 0, "posture", "expected"),
]
BUILD_CASES = [
    # problems that parse but do not fit the skeleton
    ('{"goals": [{"bone": "nosuch", "position": [0, 1, 2]}]}', 0, "goals[0].bone",
     "unknown bone 'nosuch'"),
    (f'{{"goals": [{OK}], "fixed": ["head", "nosuch"]}}', 0, "fixed[1]", "unknown bone"),
    ('{"goals": [{"bone": "lhand", "pin": "pose"}, {"bone": "lhand", "position": [1, 2, 3]}]}',
     0, "goals[1].bone", "same bone 'lhand'"),
    (f'[{{"goals": [{OK}]}}, {{"goals": [{OK}, {OK}]}}]', 1, "goals[1].bone",
     "two targets for the same part"),
    (f'{{"goals": [{OK}], "fixed": ["rclavicle", "rhumerus", "rradius", "rwrist", "rhand", '
     '"thorax", "upperback", "lowerback"]}', 0, "goals[0].bone", "nothing can move"),
]


def _message(tmp_path: Path, text: str, build: bool) -> str:
    path = tmp_path / "goals.json"
    path.write_text(text)
    with pytest.raises(GoalError) as caught:
        problems, _ = read_goals_file(path)
        if build:
            skeleton = load(default_skeleton_path()).skeleton
            for problem in problems:
                problem.build(skeleton)
    return str(caught.value)


@pytest.mark.parametrize(("text", "problem", "field", "words"), CASES + BUILD_CASES,
                         ids=[c[2] + ":" + c[3][:20] for c in CASES + BUILD_CASES])
def test_messages_name_problem_and_field(tmp_path: Path, text: str, problem: int, field: str,
                                         words: str) -> None:
    """The message parses as PATH: problem K: FIELD: message, with the right K and FIELD."""
    json.loads(text, parse_constant=lambda name: 0)  # the cases are JSON (with constants)
    message = _message(tmp_path, text, build=(text, problem, field, words) in BUILD_CASES)
    match = FORM.match(message)
    assert match, message
    assert match["path"] == str(tmp_path / "goals.json")
    assert int(match["problem"]) == problem and match["field"] == field, message
    assert words in match["message"], message


def test_valid_file_still_reads(tmp_path: Path) -> None:
    """A file with every field filled in reads, builds, and keeps its numbers."""
    path = tmp_path / "goals.json"
    path.write_text(json.dumps([{"goals": [{"bone": "rhand", "position": [1, 2, 3]},
                                           {"bone": "lfoot", "pin": "pose"}],
                                 "posture": {"weight": 0.2, "reference": "start"},
                                 "fixed": ["head"], "root": "free"}]))
    problems, is_list = read_goals_file(path)
    assert is_list and len(problems) == 1
    assert list(problems[0].goals[0].target_world) == [1.0, 2.0, 3.0]
    problems[0].build(load(default_skeleton_path()).skeleton)


def test_empty_list_names_the_file(tmp_path: Path) -> None:
    """No problem to name: the message names the file."""
    assert _message(tmp_path, "[]", build=False) == f"{tmp_path / 'goals.json'}: the list of " \
                                                    "problems is empty"
