"""The GOALS.json format of ``solve --goals`` (and of ``view --goals`` and the keys of
``edit``): goal objects, posture, fixed bones and root mode, read with messages that name the
problem index and the field.

One problem::

    {"goals": [{"bone": "rhand", "position": [x, y, z]},
               {"bone": "lhand", "position": [x, y, z], "orientation": [[...], [...], [...]],
                "weight": 1.0},
               {"bone": "lfoot", "pin": "pose"}, {"bone": "rfoot", "pin": "position"}],
     "posture": {"weight": 0.1, "reference": "rest"}, "fixed": ["head"], "root": "auto"}

or a list of such objects. ``orientation`` is a row-major world rotation (the bone's G).

Pole, aim and centre-of-mass goals (see `ikviewer.ik.goals.pole`, `aim`, `com`)::

    {"bone": "rtibia", "pole": [x, y, z]}
    {"bone": "head", "aim": [x, y, z], "axis": [ax, ay, az]}     (axis optional)
    {"com": [x, y, z], "axes": "xz"}                             (axes optional, no bone)

and, beside ``goals``, ``"masses": {"bone": m, ...}`` for the centre of mass's mass model.

Every message names the file, the problem (counted from 0, as the goals are) and the field,
in one form scripts can parse: ``PATH: problem K: FIELD: what is wrong``, FIELD a path such
as ``goals[0].position[2]``, ``posture.weight`` or ``fixed[1]`` (``PATH: problem K: what is
wrong`` for the problem as a whole). NaN, Infinity and -Infinity are refused where they
stand, in the same form.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ikviewer.errors import GoalError
from ikviewer.fileio import read_json_file
from ikviewer.ik.goals import (
    AimGoal,
    ComGoal,
    Goal,
    OrientationGoal,
    PinGoal,
    PinMode,
    PoleGoal,
    PoseGoal,
    PositionGoal,
    Posture,
)
from ikviewer.ik.goals.base import HUGE
from ikviewer.ik.goals.com import check_axes
from ikviewer.ik.problem import Problem, RootMode, build_problem
from ikviewer.model.skeleton import Skeleton

_PROBLEM = re.compile(r"problem \d+$")  # how read_goals_file names a problem
_BUILD_GOAL = re.compile(r"^goal (\d+): ")  # build_problem's "goal 3: ..."
_BUILD_GOALS = re.compile(r"^goals \[(\d+(?:, \d+)*)\]: ")  # and "goals [0, 2]: ..."
_GOAL_FIELDS = {"bone", "position", "orientation", "pin", "pole", "aim", "axis", "com",
                "axes", "weight"}
_PROBLEM_FIELDS = {"goals", "posture", "fixed", "root", "masses"}
# the fields each goal kind named by its key field takes (besides "weight")
_OWN_FIELDS = {"pole": ("bone", "pole"), "aim": ("bone", "aim", "axis"), "com": ("com", "axes")}


@dataclass(frozen=True)
class ProblemSpec:
    """One problem as the file gives it (bones by name; not yet checked against a skeleton).

    Attributes:
        goals: the goal objects.
        posture: the posture term, or None.
        fixed: bones held fixed.
        root: the root mode.
        where: how messages name it ("GOALS.json: problem 2").
        masses: {bone: mass} for a com goal's mass model (empty: the length rule).
    """

    goals: tuple[Goal, ...]
    posture: Posture | None
    fixed: tuple[str, ...]
    root: RootMode
    where: str
    masses: dict | None = None

    def build(self, skeleton: Skeleton, use_limits: bool = True, up_axis: str = "y"
              ) -> Problem:
        """The frozen `Problem` on `skeleton` (GoalError naming the problem and the field on
        bad bones: ``goals[2].bone``, ``fixed[0]``); a com goal without axes works across
        `up_axis` (the file's, `kinematics.figure`)."""
        for k, goal in enumerate(self.goals):
            if goal.bone is not None and not skeleton.has_bone(goal.bone):
                raise GoalError(f"{_field(self.where, f'goals[{k}].bone')}: unknown bone "
                                f"{goal.bone!r} in skeleton {skeleton.name!r}")
        for k, name in enumerate(self.fixed):
            if not skeleton.has_bone(name):
                raise GoalError(f"{_field(self.where, f'fixed[{k}]')}: unknown bone {name!r} "
                                f"in skeleton {skeleton.name!r}")
        try:
            return build_problem(skeleton, self.goals, posture=self.posture, fixed=self.fixed,
                                 root=self.root, use_limits=use_limits, masses=self.masses,
                                 up_axis=up_axis)
        except GoalError as exc:
            raise GoalError(f"{self.where}: {_located(str(exc))}") from None


def _field(where: str, name: str) -> str:
    """A field of a problem in the module's message form: ``PATH: problem K: goals[0]``.
    A problem named otherwise by its caller (EDITS.json's ``key 3``) keeps the caller's
    ``key 3.goals[0]`` form."""
    return f"{where}: {name}" if _PROBLEM.search(where) else f"{where}.{name}"


def _located(message: str) -> str:
    """`build_problem`'s message with its goal numbers as fields: ``goal 3: x`` ->
    ``goals[3].bone: x``; ``goals [0, 2]: x`` -> ``goals[2].bone: x (with goals[0])``."""
    one = _BUILD_GOAL.match(message)
    if one:
        return f"goals[{one.group(1)}].bone: {message[one.end():]}"
    several = _BUILD_GOALS.match(message)
    if several:
        numbers = several.group(1).split(", ")
        others = ", ".join(f"goals[{n}]" for n in numbers[:-1])
        return f"goals[{numbers[-1]}].bone: {message[several.end():]} (with {others})"
    return message


class NonFinite:
    """A NaN, Infinity or -Infinity constant read from the file, refused where it stands."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __repr__(self) -> str:
        return self.name


def _number(value: Any, where: str) -> float:
    if isinstance(value, NonFinite):
        raise GoalError(f"{where}: {value.name} is not a finite number")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise GoalError(f"{where}: {value!r} is not a number")
    try:
        number = float(value)
    except OverflowError:
        raise GoalError(f"{where}: {str(value)[:40]} is out of range") from None
    if not math.isfinite(number):
        raise GoalError(f"{where}: {value!r} is not a finite number")
    if abs(number) > HUGE:
        raise GoalError(f"{where}: {number:g} is out of range (at most {HUGE:g})")
    return number


def _vector(value: Any, where: str) -> list[float]:
    if not isinstance(value, list) or len(value) != 3:
        raise GoalError(f"{where}: expected a list [x, y, z] of 3 numbers, got {value!r}")
    return [_number(v, f"{where}[{k}]") for k, v in enumerate(value)]


def _matrix(value: Any, where: str) -> list[list[float]]:
    if not isinstance(value, list) or len(value) != 3:
        raise GoalError(f"{where}: expected a 3x3 matrix as 3 rows of 3 numbers, got {value!r}")
    return [_vector(row, f"{where}[{k}]") for k, row in enumerate(value)]


def parse_goal(entry: Any, where: str) -> Goal:
    """One goal object from its JSON form (`where` prefixes every message)."""
    if not isinstance(entry, dict):
        raise GoalError(f"{where}: expected an object with \"bone\", got {entry!r}")
    unknown = sorted(set(entry) - _GOAL_FIELDS)
    if unknown:
        raise GoalError(f"{where}: unknown field {unknown[0]!r} (a goal has "
                        f"{', '.join(sorted(_GOAL_FIELDS))})")
    own = [kind for kind in _OWN_FIELDS if kind in entry]
    if own:
        return _own_goal(entry, own, where)
    for field in ("axis", "axes"):
        if field in entry:
            raise GoalError(f"{where}.{field}: only {'an aim' if field == 'axis' else 'a com'}"
                            f" goal takes {field!r}")
    bone = entry.get("bone")
    if not isinstance(bone, str) or not bone:
        raise GoalError(f"{where}.bone: expected a bone name, got {bone!r}")
    weight = 1.0 if "weight" not in entry else _number(entry["weight"], f"{where}.weight")
    if weight <= 0:
        raise GoalError(f"{where}.weight: must be > 0, got {weight:g}")
    has_pin = "pin" in entry
    position = _vector(entry["position"], f"{where}.position") if "position" in entry else None
    rotation = _matrix(entry["orientation"], f"{where}.orientation") \
        if "orientation" in entry else None
    if has_pin and (position is not None or rotation is not None):
        raise GoalError(f"{where}: a pin holds the bone where it starts; it takes no "
                        "position or orientation (contradictory goals on one bone)")
    try:
        if has_pin:
            if entry["pin"] not in ("position", "pose"):
                raise GoalError(f"{where}.pin: must be \"position\" or \"pose\", "
                                f"got {entry['pin']!r}")
            return PinGoal(bone, PinMode(entry["pin"]), weight)
        if position is not None and rotation is not None:
            return PoseGoal(bone, position, rotation, weight)
        if position is not None:
            return PositionGoal(bone, position, weight)
        if rotation is not None:
            return OrientationGoal(bone, rotation, weight)
    except GoalError as exc:
        text = str(exc)
        if "orientation" in text and not text.startswith(where):
            raise GoalError(f"{where}.orientation: {text.split(': ', 2)[-1]}") from None
        raise
    raise GoalError(f"{where}: needs \"position\", \"orientation\" or \"pin\"")


def _weight(entry: dict, where: str) -> float:
    weight = 1.0 if "weight" not in entry else _number(entry["weight"], f"{where}.weight")
    if weight <= 0:
        raise GoalError(f"{where}.weight: must be > 0, got {weight:g}")
    return weight


def _own_goal(entry: dict, kinds: list[str], where: str) -> Goal:
    """A pole, aim or com goal (`kinds`: which of those key fields the entry has)."""
    if len(kinds) > 1:
        raise GoalError(f"{where}: one goal is one kind; it has both {kinds[0]!r} and "
                        f"{kinds[1]!r}")
    kind = kinds[0]
    allowed = {*_OWN_FIELDS[kind], "weight"}
    extra = sorted(set(entry) - allowed)
    if extra:
        raise GoalError(f"{where}.{extra[0]}: a {kind} goal takes only "
                        f"{', '.join(sorted(allowed))}")
    weight = _weight(entry, where)
    point = _vector(entry[kind], f"{where}.{kind}")
    if kind == "com":
        axes = None if "axes" not in entry else check_axes(entry["axes"], f"{where}.axes")
        return ComGoal(point, axes, weight)
    bone = entry.get("bone")
    if not isinstance(bone, str) or not bone:
        raise GoalError(f"{where}.bone: expected a bone name, got {bone!r}")
    if kind == "pole":
        return PoleGoal(bone, point, weight)
    axis = None
    if "axis" in entry:
        axis = _vector(entry["axis"], f"{where}.axis")
        if not any(axis):
            raise GoalError(f"{where}.axis: the axis must not be zero, got {axis}")
    return AimGoal(bone, point, axis, weight)


def _masses(raw: Any, where: str) -> dict[str, float]:
    """The problem's masses ({bone: number >= 0}); unknown bones are found by `build`."""
    if not isinstance(raw, dict):
        raise GoalError(f"{where}: expected an object {{\"bone\": mass}}, got {raw!r}")
    out = {}
    for name, value in raw.items():
        mass = _number(value, f"{where}.{name}")
        if mass < 0:
            raise GoalError(f"{where}.{name}: a mass must be >= 0, got {mass:g}")
        out[str(name)] = mass
    return out


def parse_problem(data: Any, where: str) -> ProblemSpec:
    """One problem object (goals, posture, fixed, root) from its JSON form."""
    if not isinstance(data, dict):
        raise GoalError(f"{where}: expected an object with \"goals\", got "
                        f"{type(data).__name__}")
    unknown = sorted(set(data) - _PROBLEM_FIELDS)
    if unknown:
        raise GoalError(f"{where}: unknown field {unknown[0]!r} (a problem has "
                        f"{', '.join(sorted(_PROBLEM_FIELDS))})")
    goals = data.get("goals")
    if not isinstance(goals, list) or not goals:
        raise GoalError(f"{_field(where, 'goals')}: expected a non-empty list of goals, "
                        f"got {goals!r}")
    parsed = tuple(parse_goal(g, _field(where, f"goals[{k}]")) for k, g in enumerate(goals))
    posture = None
    if data.get("posture") is not None:
        raw = data["posture"]
        if not isinstance(raw, dict) or set(raw) - {"weight", "reference", "stiffness"}:
            raise GoalError(f"{_field(where, 'posture')}: expected {{\"weight\": w, \"reference\": "
                            f"\"rest\"|\"start\"}}, got {raw!r}")
        weight = _number(raw.get("weight", 0.1), _field(where, "posture.weight"))
        stiffness = raw.get("stiffness", {})
        if not isinstance(stiffness, dict):
            raise GoalError(f"{_field(where, 'posture.stiffness')}: expected {{bone: number}}")
        stiffness = {str(k): _number(v, _field(where, f"posture.stiffness.{k}"))
                     for k, v in stiffness.items()}
        reference = raw.get("reference", "rest")
        if reference not in ("rest", "start"):
            raise GoalError(f"{_field(where, 'posture.reference')}: must be \"rest\" or "
                            f"\"start\", got {reference!r}")
        try:
            posture = Posture(weight, reference, stiffness)
        except GoalError as exc:
            raise GoalError(_field(where, str(exc))) from None
    fixed = data.get("fixed", [])
    if not isinstance(fixed, list) or not all(isinstance(b, str) for b in fixed):
        raise GoalError(f"{_field(where, 'fixed')}: expected a list of bone names, got {fixed!r}")
    root = data.get("root", "auto")
    try:
        root_mode = RootMode(root)
    except ValueError:
        raise GoalError(f"{_field(where, 'root')}: must be \"auto\", \"free\" or \"fixed\", "
                        f"got {root!r}") from None
    masses = _masses(data["masses"], _field(where, "masses")) if "masses" in data else None
    return ProblemSpec(parsed, posture, tuple(fixed), root_mode, where, masses)


def read_goals_file(path: str | Path) -> tuple[list[ProblemSpec], bool]:
    """The problems of a GOALS.json file, and whether the file held a list of them.

    Raises:
        UsageError: unreadable file or bad JSON.
        GoalError: any field that makes no sense (the message names problem and field).
    """
    data = read_json_file(path, "goals file", GoalError, parse_constant=NonFinite)
    if isinstance(data, list):
        if not data:
            raise GoalError(f"{path}: the list of problems is empty")
        return [parse_problem(p, f"{path}: problem {k}") for k, p in enumerate(data)], True
    return [parse_problem(data, f"{path}: problem 0")], False
